"""A dataset's content digest: the same episodes recorded again are the same data to a finished run."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.data.dataset import dataset_digest, load_dataset, record_dataset
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
from fisher.learn.offline import CHECKPOINT_FILE, CHECKPOINT_KIND, OfflineConfig, train_offline_to_end
from fisher.learn.runfiles import file_digest
from fisher.sim.record import read_npz

torch.set_num_threads(1)


class Steering:
    name = "steering"

    def reset(self, env):
        pass

    def act(self, obs, world):
        return np.stack([np.full(len(obs), 1.4), 0.3 * np.tanh(obs[:, 0])], axis=-1)


def _record(path, seeds=(0,)):
    record_dataset(make_env("1", 2, sim="sim2"), Steering(), list(seeds), scenario="1", expert="steering",
                   randomize=False, path=path, progress=False)
    return path


def _rewrite(path, change):
    """Write the file's arrays again with ``change(arrays)`` applied (as a later recording would)."""
    arrays = read_npz(path, "dataset")
    change(arrays)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def _restamp(arrays, when="2031-01-01T00:00:00+00:00", version="9.9.9"):
    meta = json.loads(str(arrays["metadata"]))
    arrays["metadata"] = np.array(json.dumps(dict(meta, created_utc=when, software_version=version)), dtype=np.str_)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("digest") / "a.npz")


def test_the_digest_ignores_when_and_by_which_release_a_file_was_written(recorded, tmp_path):
    again = tmp_path / "again.npz"
    again.write_bytes(recorded.read_bytes())
    _rewrite(again, _restamp)
    assert file_digest(again) != file_digest(recorded)
    assert dataset_digest(again) == dataset_digest(recorded)
    assert load_dataset(again).metadata["created_utc"] == "2031-01-01T00:00:00+00:00"


def test_the_digest_ignores_the_controllers_name_which_may_hold_a_folder(recorded, tmp_path):
    moved = tmp_path / "moved.npz"
    moved.write_bytes(recorded.read_bytes())

    def rename(arrays):
        arrays["ep00000__controller"] = np.array("maigdt:/another/folder/runs/x", dtype=np.str_)
    _rewrite(moved, rename)
    assert str(read_npz(moved, "dataset")["ep00000__controller"]) == "maigdt:/another/folder/runs/x"
    assert dataset_digest(moved) == dataset_digest(recorded)


@pytest.mark.parametrize("change", ["action", "expert", "episode"])
def test_the_digest_follows_what_the_file_holds(recorded, tmp_path, change):
    other = tmp_path / "other.npz"
    if change == "episode":
        _record(other, seeds=(1,))
    else:
        other.write_bytes(recorded.read_bytes())

        def edit(arrays):
            if change == "action":
                arrays["ep00000__actions"] = arrays["ep00000__actions"].copy()
                arrays["ep00000__actions"][3, 1, 0] += 1e-6
            else:
                meta = json.loads(str(arrays["metadata"]))
                arrays["metadata"] = np.array(json.dumps(dict(meta, expert="someone else")), dtype=np.str_)
        _rewrite(other, edit)
    assert dataset_digest(other) != dataset_digest(recorded)


def test_the_digest_refuses_a_file_that_is_no_dataset(tmp_path):
    np.savez(tmp_path / "x.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="dataset_schema_version' missing"):
        dataset_digest(tmp_path / "x.npz")
    np.savez(tmp_path / "m.npz", dataset_schema_version=np.array(1), metadata=np.array("[1, 2]"))
    with pytest.raises(ValueError, match="expected a JSON object"):
        dataset_digest(tmp_path / "m.npz")
    (tmp_path / "y.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a valid .npz"):
        dataset_digest(tmp_path / "y.npz")


def test_a_finished_run_is_read_back_on_its_data_recorded_again_and_refused_on_other_data(recorded, tmp_path):
    data = tmp_path / "data.npz"
    data.write_bytes(recorded.read_bytes())
    learner = MAIGDTOfflineConfig(MAIGDTConfig(z_dim=4, context=4, layers=1, heads=1, embed=16, batch_size=8))
    cfg = OfflineConfig(steps=2, eval_every=2, checkpoint_every=2, eval_episodes=1, randomize=False)
    ref = NormalisedReward(random=-3000.0, expert=-50.0)
    rows = train_offline_to_end(learner, cfg, [data], tmp_path / "run", ref)
    _, meta = load_checkpoint(tmp_path / "run" / CHECKPOINT_FILE, CHECKPOINT_KIND)
    assert meta["datasets"][0]["content_sha256"] == dataset_digest(data)
    stamp = (tmp_path / "run" / CHECKPOINT_FILE).stat().st_mtime_ns

    _rewrite(data, _restamp)  # the same episodes, recorded in another session
    assert train_offline_to_end(learner, cfg, [data], tmp_path / "run", ref) == rows
    assert (tmp_path / "run" / CHECKPOINT_FILE).stat().st_mtime_ns == stamp  # read back, not trained again

    _record(data, seeds=(1,))  # other episodes under the same name
    with pytest.raises(ValueError, match="trained on other data"):
        train_offline_to_end(learner, cfg, [data], tmp_path / "run", ref)
