"""EpisodeRecord: validation, builder, exact .npz round trip, atomic writes, bad files."""
from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest

from fisher.sim import record as record_mod
from fisher.sim.record import EpisodeRecord, RecordBuilder

DT = 0.08
N, T = 3, 7


def build(seed=11, obstacles=((0.0, 18.0, 8.0), (0.0, -18.0, 8.0)), extras=None) -> EpisodeRecord:
    """A random but valid episode through the builder, the simulator's path."""
    rng = np.random.default_rng(seed)
    b = RecordBuilder(DT, "scenario4", seed, "sim2", "mixed", "mpc", obstacles)
    for k in range(T + 1):
        if k:
            b.add_step(rng.uniform(-1, 1, (N, 2)), rng.normal(size=N), rng.normal(size=(N, 4)))
        b.add_state(rng.normal(size=(N, 6)), rng.normal(size=(N, 2)), rng.normal(size=2),
                    rng.normal(size=2), k * DT)
    return b.finish(False, True, "time_limit", extras=extras)


EXTRAS = {"action_clip_count": np.array([3, 0, 1], dtype=np.int64),
          "solver_failures": np.array(2, dtype=np.int32),
          "solve_time_s": np.array([0.01, np.nan, 0.02]),
          "used_warm_start": np.array([True, False])}


def assert_same(a: EpisodeRecord, b: EpisodeRecord) -> None:
    for name in ("dt_s", "scenario", "seed", "sim", "reward_setting", "controller",
                 "terminated", "truncated", "termination_reason"):
        assert getattr(a, name) == getattr(b, name), name
        assert type(getattr(a, name)) is type(getattr(b, name)), name
    for name in ("t_s", "auv_state", "auv_vel_xy", "target_pos", "target_vel", "actions", "rewards",
                 "reward_terms", "obstacles"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert a.extras.keys() == b.extras.keys()
    for k in a.extras:
        assert a.extras[k].dtype == b.extras[k].dtype
        assert np.array_equal(a.extras[k], b.extras[k], equal_nan=a.extras[k].dtype.kind == "f"), k


def fields(rec: EpisodeRecord) -> dict:
    names = EpisodeRecord.__dataclass_fields__
    return {k: getattr(rec, k) for k in names}


# ------------------------------------------------------------------ builder


def test_builder_shapes_and_sizes():
    rec = build()
    assert (rec.n_agents, rec.n_steps, rec.n_obstacles) == (N, T, 2)
    assert rec.auv_state.shape == (T + 1, N, 6) and rec.actions.shape == (T, N, 2)
    assert rec.reward_terms.shape == (T, N, 4) and rec.t_s[0] == 0.0


def test_builder_copies_inputs():
    b = RecordBuilder(DT, "s", -1, "sim1", "split", "", [])
    state = np.zeros((2, 6))
    b.add_state(state, np.zeros((2, 2)), np.zeros(2), np.zeros(2), 0.0)
    action = np.ones((2, 2))
    b.add_step(action, np.zeros(2), np.zeros((2, 4)))
    state[:] = 5.0  # the simulator reuses its buffers
    action[:] = 7.0
    b.add_state(state, np.zeros((2, 2)), np.zeros(2), np.zeros(2), DT)
    rec = b.finish(False, False, "")
    assert np.all(rec.auv_state[0] == 0.0) and np.all(rec.auv_state[1] == 5.0)
    assert np.all(rec.actions == 1.0)
    assert rec.obstacles.shape == (0, 3)


def test_record_copies_its_arrays():
    f = fields(build())
    rewards = f["rewards"]
    rec = EpisodeRecord(**f)
    rewards[:] = 99.0
    assert not np.any(rec.rewards == 99.0)


def test_builder_order_and_shapes_are_checked():
    b = RecordBuilder(DT, "s", 0, "sim1", "cooperative", "apf", [])
    with pytest.raises(RuntimeError, match="add_state"):
        b.add_step(np.zeros((2, 2)), np.zeros(2), np.zeros((2, 4)))
    b.add_state(np.zeros((2, 6)), np.zeros((2, 2)), np.zeros(2), np.zeros(2), 0.0)
    with pytest.raises(RuntimeError, match="twice"):
        b.add_state(np.zeros((2, 6)), np.zeros((2, 2)), np.zeros(2), np.zeros(2), DT)
    with pytest.raises(ValueError, match="reward_terms"):
        b.add_step(np.zeros((2, 2)), np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="termination_reason"):
        b.finish(False, False, "time_limit")  # truncated=False contradicts the reason
    zero_step = b.finish(False, False, "")  # the builder survives; T = 0 is a valid record
    assert zero_step.n_steps == 0 and zero_step.actions.shape == (0, 2, 2)
    with pytest.raises(RuntimeError, match="finish"):
        b.add_step(np.zeros((2, 2)), np.zeros(2), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="obstacles"):
        RecordBuilder(DT, "s", 0, "sim1", "cooperative", "apf", np.zeros((2, 2)))


# --------------------------------------------------------------- validation


@pytest.mark.parametrize("field, value, message", [
    ("auv_state", np.zeros((T + 1, N, 5)), "auv_state.*expected shape"),
    ("actions", np.zeros((T + 1, N, 2)), "actions.*expected shape"),
    ("target_pos", np.zeros((T, 2)), "target_pos"),
    ("obstacles", np.zeros((2, 2)), "obstacles"),
    ("dt_s", 0.0, "dt_s"),
    ("dt_s", -0.08, "dt_s"),
    ("sim", "sim3", "sim"),
    ("reward_setting", "selfish", "reward_setting"),
    ("termination_reason", "exploded", "termination_reason"),
    ("terminated", "yes", "terminated"),
    ("seed", 1.5, "seed"),
    ("extras", {"not an identifier": np.zeros(2)}, "identifier"),
    ("extras", {"objs": np.array([{}, 1], dtype=object)}, "objs"),
])
def test_validation_names_the_field(field, value, message):
    f = fields(build())
    f[field] = value
    with pytest.raises(ValueError, match=message):
        EpisodeRecord(**f)


def test_validation_of_values():
    f = fields(build())
    f["rewards"] = f["rewards"].copy()
    f["rewards"][2, 1] = np.nan
    with pytest.raises(ValueError, match=r"rewards: expected finite.*\(2, 1\)"):
        EpisodeRecord(**f)
    f = fields(build())
    f["t_s"] = f["t_s"].copy()
    f["t_s"][4] = f["t_s"][3]
    with pytest.raises(ValueError, match="t_s.*increasing"):
        EpisodeRecord(**f)
    f = fields(build())
    f["t_s"] = f["t_s"] + 1.0
    with pytest.raises(ValueError, match=r"t_s\[0\] = 0"):
        EpisodeRecord(**f)
    f = fields(build())
    f["terminated"], f["truncated"] = True, False  # reason still "time_limit"
    with pytest.raises(ValueError, match="termination_reason"):
        EpisodeRecord(**f)
    f["termination_reason"] = "collision"
    assert EpisodeRecord(**f).terminated


def test_validate_catches_later_in_place_edits():
    rec = build()
    rec.rewards = np.zeros((T - 1, N))
    with pytest.raises(ValueError, match="rewards"):
        rec.validate()


# ------------------------------------------------------------------ file I/O


@pytest.mark.parametrize("obstacles", [((0.0, 18.0, 8.0), (0.0, -18.0, 8.0)), ()])
def test_round_trip_is_exact(tmp_path, obstacles):
    rec = build(obstacles=obstacles, extras=EXTRAS)
    path = rec.save(tmp_path / "ep.npz")
    assert_same(rec, EpisodeRecord.load(path))


def test_round_trip_of_empty_strings_and_zero_steps(tmp_path):
    b = RecordBuilder(DT, "", -1, "sim1", "split", "", [])
    b.add_state(np.ones((2, 6)), np.zeros((2, 2)), np.zeros(2), np.zeros(2), 0.0)
    rec = b.finish(False, False, "")
    assert_same(rec, EpisodeRecord.load(rec.save(tmp_path / "empty.npz")))


def test_file_layout_needs_no_pickle(tmp_path):
    path = build(extras=EXTRAS).save(tmp_path / "ep.npz")
    with np.load(path, allow_pickle=False) as npz:
        assert int(npz["schema_version"]) == 1
        assert npz["scenario"].shape == () and npz["scenario"].dtype.kind == "U"
        assert "extra__action_clip_count" in npz.files


def test_save_is_atomic(tmp_path, monkeypatch):
    rec = build()
    path = tmp_path / "ep.npz"
    rec.save(path)
    assert os.listdir(tmp_path) == ["ep.npz"]  # no temp file left behind
    before = path.read_bytes()

    def failing_savez(f, **arrays):
        f.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(record_mod.np, "savez", failing_savez)
    with pytest.raises(OSError, match="disk full"):
        build(seed=12).save(path)
    assert os.listdir(tmp_path) == ["ep.npz"]  # temp removed
    assert path.read_bytes() == before  # the old file is intact


def test_save_into_missing_folder_is_an_error(tmp_path):
    target = tmp_path / "no_such_dir" / "ep.npz"
    with pytest.raises(FileNotFoundError, match="path=.*no_such_dir.*does not exist"):
        build().save(target)
    assert not (tmp_path / "no_such_dir").exists()


def test_load_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        EpisodeRecord.load(tmp_path / "nothing.npz")


def resave(tmp_path, src, name="bad.npz", drop=(), **replace):
    """Copy the arrays of ``src`` into a new .npz with keys dropped or replaced."""
    with np.load(src) as npz:
        arrays = {k: npz[k] for k in npz.files if k not in drop}
    arrays.update(replace)
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


@pytest.fixture
def good_file(tmp_path):
    return build(extras=EXTRAS).save(tmp_path / "good.npz")


def test_corrupted_file(tmp_path):
    path = tmp_path / "noise.npz"
    path.write_bytes(np.random.default_rng(0).bytes(4000))
    with pytest.raises(ValueError, match="noise.npz"):
        EpisodeRecord.load(path)


def test_truncated_file(tmp_path, good_file):
    data = good_file.read_bytes()
    path = tmp_path / "cut.npz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut.npz"):
        EpisodeRecord.load(path)


def test_damaged_member(tmp_path, good_file):
    # A valid zip whose auv_state member is not a valid .npy.
    path = tmp_path / "member.npz"
    with zipfile.ZipFile(good_file) as zin, zipfile.ZipFile(path, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            zout.writestr(item, data[:20] if item.filename == "auv_state.npy" else data)
    with pytest.raises(ValueError, match="member.npz.*auv_state"):
        EpisodeRecord.load(path)


def test_missing_key(tmp_path, good_file):
    with pytest.raises(ValueError, match="bad.npz.*'target_vel'.*missing"):
        EpisodeRecord.load(resave(tmp_path, good_file, drop=("target_vel",)))


def test_wrong_shape(tmp_path, good_file):
    path = resave(tmp_path, good_file, auv_state=np.zeros((T + 1, N, 4)))
    with pytest.raises(ValueError, match="bad.npz.*auv_state.*expected shape"):
        EpisodeRecord.load(path)


def test_wrong_dtypes(tmp_path, good_file):
    with pytest.raises(ValueError, match="'actions'.*float"):
        EpisodeRecord.load(resave(tmp_path, good_file, actions=np.zeros((T, N, 2), dtype=np.int64)))
    with pytest.raises(ValueError, match="'scenario'.*unicode"):
        EpisodeRecord.load(resave(tmp_path, good_file, scenario=np.array([1.0])))


def test_unexpected_key(tmp_path, good_file):
    with pytest.raises(ValueError, match="'surprise'.*unexpected"):
        EpisodeRecord.load(resave(tmp_path, good_file, surprise=np.zeros(2)))


UNPICKLED = []


class Booby:
    """Unpickling this appends to UNPICKLED: proof that pickle ran."""

    def __reduce__(self):
        return (UNPICKLED.append, ("unpickled!",))


@pytest.mark.parametrize("key", ["scenario", "extra__payload"])
def test_pickled_object_array_is_refused_not_unpickled(tmp_path, good_file, key):
    payload = np.array([Booby()], dtype=object)
    path = resave(tmp_path, good_file, **{key: payload})
    with pytest.raises(ValueError, match=f"bad.npz.*{key}.*pickled object array.*refused"):
        EpisodeRecord.load(path)
    assert UNPICKLED == []


@pytest.mark.parametrize("version, message", [(2, "unsupported version 2"),
                                              (np.array(1.0), "0-d int")])
def test_wrong_schema_version(tmp_path, good_file, version, message):
    path = resave(tmp_path, good_file, schema_version=np.array(version))
    with pytest.raises(ValueError, match=f"schema_version.*{message}"):
        EpisodeRecord.load(path)
    path = resave(tmp_path, good_file, name="nov.npz", drop=("schema_version",))
    with pytest.raises(ValueError, match="schema_version.*missing"):
        EpisodeRecord.load(path)


def test_npy_instead_of_npz(tmp_path):
    path = tmp_path / "single.npy"
    np.save(path, np.zeros(3))
    with pytest.raises(ValueError, match="single.npy.*npz"):
        EpisodeRecord.load(path)


def test_random_bytes_are_not_a_valid_npz_and_no_pickle_hint(tmp_path):
    path = tmp_path / "noise.npz"
    path.write_bytes(np.random.default_rng(1).bytes(4000))
    with pytest.raises(ValueError) as e:
        EpisodeRecord.load(path)
    msg = str(e.value)
    assert str(path) in msg and "not a valid .npz file" in msg
    assert "unsafely" not in msg and "allow_pickle" not in msg and "pickle" not in msg
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty.npz: not a valid .npz file \\(the file is empty\\)"):
        EpisodeRecord.load(empty)


def test_a_folder_is_reported_as_a_folder(tmp_path):
    folder = tmp_path / "records.npz"
    folder.mkdir()
    with pytest.raises(ValueError, match="records.npz: is a folder, not a file") as e:
        EpisodeRecord.load(folder)
    assert "no such file" not in str(e.value)
