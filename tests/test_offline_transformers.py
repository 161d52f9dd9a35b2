"""MAIGDT and DT as learners of the offline loop (fisher.learn.offline) and of ``fisher train``."""
from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.cli import main
from fisher.data.dataset import load_dataset, record_dataset
from fisher.data.rollout import rollout
from fisher.learn import offline as offline_module
from fisher.learn.buffers import TrajectoryWindows
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.dt import DTConfig, target_return
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.maigdt import MAIGDTConfig, MAIGDTLearner, MAIGDTOfflineConfig, load_maigdt
from fisher.learn.offline import OfflineConfig, train_offline
from fisher.policies import make_policy
from resume_check import assert_same_arrays, comparable, interrupted_then_resumed

torch.set_num_threads(1)
REFERENCE = NormalisedReward(random=-3000.0, expert=-50.0)
TINY = dict(context=4, layers=1, heads=1, embed=16, batch_size=8)


class SteeringPolicy:
    """A simple state-dependent expert: full speed, turn rate set by the first observation entry."""

    name = "steering"

    def reset(self, env):
        self.env = env

    def act(self, obs, world):
        return np.stack([np.full(len(obs), 1.5), 0.2 * np.tanh(obs[:, 0])], axis=-1)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """Two files of scenario 1, N = 2: two episodes (seeds 0, 1), one episode (seed 2)."""
    root = tmp_path_factory.mktemp("data")
    env = make_env("1", 2, sim="sim2")
    for name, seeds in (("a.npz", [0, 1]), ("b.npz", [2])):
        record_dataset(env, SteeringPolicy(), seeds, scenario="1", expert="steering", randomize=False,
                       path=root / name, progress=False)
    return root / "a.npz", root / "b.npz"


def _cfg(**kw):
    return OfflineConfig(**dict(dict(steps=4, eval_every=2, checkpoint_every=2, eval_episodes=2, randomize=False),
                                **kw))


LEARNER_CFGS = {"maigdt": MAIGDTOfflineConfig(MAIGDTConfig(z_dim=4, **TINY)), "dt": DTConfig(**TINY)}


def test_windows_pool_several_files(datasets):
    a, b = (load_dataset(p) for p in datasets)
    pooled = TrajectoryWindows([a, b], context=4, seed=0)
    assert list(pooled.steps) == list(TrajectoryWindows(a, 4).steps) + list(TrajectoryWindows(b, 4).steps)
    w = pooled.window(2, 1, 3)  # episode 2 is b's first
    np.testing.assert_array_equal(w["states"][:4], b.episodes[0].extras["observations"][0:4, 1])


@pytest.mark.parametrize("algorithm", ["maigdt", "dt"])
def test_offline_transformer_resume_equals_uninterrupted(algorithm, datasets, tmp_path, monkeypatch):
    learner, cfg = LEARNER_CFGS[algorithm], _cfg()
    full = train_offline(learner, cfg, list(datasets), tmp_path / "full", reference=REFERENCE, progress=False)
    assert [r["step"] for r in full] == [2, 4] and all(np.isfinite(r["action_mse"]) for r in full)
    for name in ("log.csv", "curve.png", "policy.safetensors", "checkpoint.safetensors", "config.json"):
        assert (tmp_path / "full" / name).is_file(), name
    assert "action_mse" in (tmp_path / "full" / "log.csv").read_text().splitlines()[0]
    derived = json.loads((tmp_path / "full" / "config.json").read_text())["derived"]
    if algorithm == "maigdt":
        assert derived["demonstration"]["source"] == "training dataset 0" and derived["demonstration"]["seed"] == 0
    else:
        assert derived["target_return"]["dataset"] in (0, 1) and len(derived["target_return"]["target_return"]) == 2

    resumed = interrupted_then_resumed(
        monkeypatch, offline_module,
        lambda: train_offline(learner, cfg, list(datasets), tmp_path / "cut", reference=REFERENCE, progress=False),
        lambda: train_offline(None, None, None, tmp_path / "cut", resume=True, progress=False))
    assert comparable(resumed) == comparable(full)
    a, meta_a = load_checkpoint(tmp_path / "full" / "policy.safetensors", algorithm)
    b, _ = load_checkpoint(tmp_path / "cut" / "policy.safetensors", algorithm)
    assert meta_a["updates"] == 4
    assert_same_arrays(a, b)


def test_maigdt_policy_file_carries_its_demonstration_and_runs_in_sim2(datasets, tmp_path):
    demo = load_dataset(datasets[1])  # --demo: the first episode of this file conditions evaluation
    learner = MAIGDTOfflineConfig(MAIGDTConfig(z_dim=4, **TINY), demo=str(datasets[1]))
    train_offline(learner, _cfg(steps=2), [datasets[0]], tmp_path / "run", reference=REFERENCE, progress=False)
    _, carried = load_maigdt(tmp_path / "run" / "policy.safetensors")
    np.testing.assert_array_equal(carried, demo.episodes[0].extras["observations"])
    policy = make_policy(f"maigdt:{tmp_path / 'run'}")
    rec = rollout(make_env("1", 2, sim="sim2"), policy, seed=5)
    assert rec.n_steps >= 1 and np.all(np.isfinite(rec.actions))
    assert np.all(rec.actions[:, :, 0] >= 0.0)
    dt = make_policy(f"dt:{_dt_run(datasets, tmp_path)}")
    rec = rollout(make_env("1", 2, sim="sim2"), dt, seed=5)
    assert rec.n_steps >= 1 and np.all(np.isfinite(rec.actions))


def _dt_run(datasets, tmp_path):
    train_offline(LEARNER_CFGS["dt"], _cfg(steps=2), list(datasets), tmp_path / "dt", reference=REFERENCE,
                  progress=False)
    return tmp_path / "dt"


def test_dt_target_is_the_best_full_length_episode(datasets):
    ds = [load_dataset(p) for p in datasets]
    target, source = target_return(ds, "1")
    rets = [(d, e, r.extras["rewards_all_settings"][:, 0].sum(axis=0)) for d, x in enumerate(ds)
            for e, r in enumerate(x.episodes) if not r.terminated] or \
        [(d, e, r.extras["rewards_all_settings"][:, 0].sum(axis=0)) for d, x in enumerate(ds)
         for e, r in enumerate(x.episodes)]
    d, e, best = max(rets, key=lambda x: x[2].mean())
    assert (source["dataset"], source["episode"]) == (d, e)
    np.testing.assert_allclose(target, best, rtol=1e-6)


def test_cli_train_transformers_refuses_bad_input_before_any_work(datasets, tmp_path, capsys):
    ds = str(datasets[0])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "f").write_text("x")
    cases = [
        (["train", "maigdt", "--dataset", ds, "--out", str(tmp_path / "full")], "not empty"),
        (["train", "dt", "--dataset", ds, "--agents", "3", "--out", str(tmp_path / "a")], "2 AUVs"),
        (["train", "maigdt", "--dataset", ds, "--dataset", str(tmp_path / "none.npz"),
          "--out", str(tmp_path / "b")], "none.npz"),
        (["train", "dt", "--dataset", ds, "--demo", ds, "--out", str(tmp_path / "c")], "--demo"),
        (["train", "maigdt", "--dataset", ds, "--demo", str(tmp_path / "none.npz"), "--out", str(tmp_path / "d")],
         "none.npz"),
        (["train", "maigdt", "--dataset", ds, "--scenario", "2", "--out", str(tmp_path / "e")], "scenario"),
        (["train", "maigdt", "--dataset", ds, "--demo", ds, "--scenario", "2", "--out", str(tmp_path / "f")],
         "scenario"),
        (["train", "dt", "--resume", str(tmp_path / "full")], "checkpoint"),
        (["train", "dt", "--dataset", ds, "--history-weight", "1", "--out", str(tmp_path / "h")], "--history-weight"),
        (["train", "dt", "--dataset", ds, "--correction-weight", "3", "--out", str(tmp_path / "i")],
         "--correction-weight"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv
    with pytest.raises(SystemExit):  # argparse's own refusal of a value out of range
        main(["train", "maigdt", "--dataset", ds, "--history-weight", "-1", "--out", str(tmp_path / "g")])
    assert "--history-weight must be a number in [0.0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "maigdt", "--dataset", ds, "--correction-weight", "0.5", "--out", str(tmp_path / "j")])
    assert "--correction-weight must be a number in [1.0" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]


def test_maigdt_draws_its_windows_with_the_configs_correction_weight(datasets):
    ds = [load_dataset(p) for p in datasets]
    cfg = _cfg().env_config()
    lim = cfg.limits
    learner = MAIGDTLearner.from_datasets(
        dataclasses.replace(LEARNER_CFGS["maigdt"], correction_weight=4.0), ds, 2, cfg.obs_dim(2),
        [0.0, -lim.w_max_radps], [lim.v_max_mps, lim.w_max_radps], "1")
    assert learner.make_sampler(ds, seed=0).correction_weight == 4.0
    with pytest.raises(ValueError, match="correction_weight must be a number"):
        MAIGDTOfflineConfig(correction_weight=0.0)


@pytest.mark.parametrize("algorithm", ["maigdt", "dt"])
def test_batched_evaluation_actor_acts_as_the_policy_does_in_one_env(algorithm, datasets):
    """The loop's evaluation (E episodes in one BatchEnv, DT told each step's rewards through
    ``observe``) takes the actions the single-env policy takes in a rollout of the same seed."""
    from fisher.learn.evaluate import batch_returns
    from fisher.learn.offline import LEARNERS
    cfg = _cfg()
    env_cfg = cfg.env_config()
    torch.manual_seed(0)
    ds = [load_dataset(p) for p in datasets]
    lim = env_cfg.limits
    learner = LEARNERS[algorithm][1].from_datasets(LEARNER_CFGS[algorithm], ds, 2, env_cfg.obs_dim(2),
                                                   [0.0, -lim.w_max_radps], [lim.v_max_mps, lim.w_max_radps], "1")
    actor, taken = learner.evaluation_actor(), []

    class Recording:
        def __call__(self, obs):
            taken.append(actor(obs))
            return taken[-1]
    if hasattr(actor, "observe"):
        Recording.observe = lambda self, terms, reward_config: actor.observe(terms, reward_config)
    batch_returns(Recording(), "1", 2, env_cfg, [7, 7])
    if algorithm == "maigdt":
        from fisher.learn.maigdt import MAIGDTPolicy
        policy = MAIGDTPolicy(learner.model, learner.demonstration.numpy())
    else:
        from fisher.learn.dt import DTPolicy
        policy = DTPolicy(learner.model, learner.target_return.numpy())
    rec = rollout(make_env("1", 2, sim="sim2", randomize=False), policy, seed=7)
    batched = np.stack(taken)[: rec.n_steps]
    assert len(taken) >= rec.n_steps > 30
    np.testing.assert_allclose(batched[:, 0], rec.actions, atol=1e-4)
    np.testing.assert_allclose(batched[:, 1], rec.actions, atol=1e-4)


def test_a_moved_maigdt_run_goes_on_from_its_files_new_places(datasets, tmp_path, monkeypatch):
    """An interrupted run moved with its data (an experiment folder copied elsewhere): the stored
    absolute paths are gone, the files' new places are given, and the run ends as it would have."""
    import shutil
    from fisher.learn.offline import train_offline_to_end
    home = tmp_path / "a"
    (home / "data").mkdir(parents=True)
    for p in datasets:
        shutil.copy(p, home / "data" / p.name)

    def at(root):  # the learner config and the dataset list of a home folder
        return (MAIGDTOfflineConfig(MAIGDTConfig(z_dim=4, **TINY), demo=str(root / "data" / "b.npz")),
                [root / "data" / "a.npz"])
    learner, files = at(home)
    cfg = _cfg()
    full = train_offline(learner, cfg, files, tmp_path / "full", reference=REFERENCE, progress=False)

    real_save = offline_module.save_checkpoint

    def save_then_interrupt(*args, **kwargs):
        real_save(*args, **kwargs)
        raise KeyboardInterrupt
    monkeypatch.setattr(offline_module, "save_checkpoint", save_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        train_offline(learner, cfg, files, home / "run", reference=REFERENCE, progress=False)
    monkeypatch.setattr(offline_module, "save_checkpoint", real_save)
    moved = tmp_path / "b"
    shutil.move(home, moved)
    # Not told where the files went: a clear error naming each missing file and the fix.
    with pytest.raises(ValueError, match=r"demo file .*b\.npz.* is not there.*--demo FILE"):
        train_offline(None, None, None, moved / "run", resume=True, progress=False)
    learner_b, files_b = at(moved)
    with pytest.raises(ValueError, match=r"dataset .*a\.npz.* is not there.*--dataset FILE"):
        train_offline(learner_b, None, None, moved / "run", resume=True, progress=False)
    # A "moved" config of other settings is refused, not silently replaced by the stored one.
    with pytest.raises(ValueError, match="other settings"):
        train_offline(MAIGDTOfflineConfig(MAIGDTConfig(z_dim=4, history_weight=1.0, **TINY), demo=learner_b.demo),
                      None, files_b, moved / "run", resume=True, progress=False)
    # Another demonstration at the file's new place, alike in every recorded fact (seed, expert,
    # scenario, length) but with other states, is refused by content.
    from fisher.data.dataset import save_dataset
    demo = load_dataset(moved / "data" / "b.npz")
    demo.episodes[0].extras["observations"] = demo.episodes[0].extras["observations"] + np.float32(0.25)
    other_demo = save_dataset(demo, moved / "data" / "other.npz")
    with pytest.raises(ValueError, match="not the one the run began with"):
        train_offline(MAIGDTOfflineConfig(learner_b.model, demo=str(other_demo)), None, files_b, moved / "run",
                      resume=True, progress=False)
    # What an experiment asks: the same settings with the files at their new places.
    rows = train_offline_to_end(learner_b, cfg, files_b, moved / "run", REFERENCE)
    assert comparable(rows) == comparable(full)
    _, meta = load_checkpoint(moved / "run" / "checkpoint.safetensors", offline_module.CHECKPOINT_KIND)
    assert meta["config"]["learner"]["demo"] == str(moved / "data" / "b.npz")  # where the file is now
    assert meta["datasets"][0]["path"] == str((moved / "data" / "a.npz").resolve())
    # Asked again once finished, from yet another place: read back, not retrained, not refused.
    shutil.move(moved, tmp_path / "c")
    learner_c, files_c = at(tmp_path / "c")
    assert comparable(train_offline_to_end(learner_c, cfg, files_c, tmp_path / "c" / "run", REFERENCE)) == \
        comparable(full)
    # Other settings in the same folder are still refused.
    other = MAIGDTOfflineConfig(MAIGDTConfig(z_dim=8, **TINY), demo=learner_c.demo)
    with pytest.raises(ValueError, match="other settings"):
        train_offline_to_end(other, cfg, files_c, tmp_path / "c" / "run", REFERENCE)


def test_cli_history_weight_reaches_the_model_config(datasets, tmp_path):
    out = tmp_path / "run"
    assert main(["train", "maigdt", "--dataset", str(datasets[0]), "--history-weight", "0.5", "--steps", "2",
                 "--eval-every", "2", "--checkpoint-every", "2", "--eval-episodes", "1", "--nominal", "--quiet",
                 "--out", str(out)]) == 0
    assert json.loads((out / "config.json").read_text())["learner"]["model"]["history_weight"] == 0.5
    model, _ = load_maigdt(out / "policy.safetensors")
    assert model.config.history_weight == 0.5 and model.config.action_tokens is True
    assert main(["train", "maigdt", "--dataset", str(datasets[0]), "--no-action-tokens", "--steps", "2",
                 "--eval-every", "2", "--checkpoint-every", "2", "--eval-episodes", "1", "--nominal", "--quiet",
                 "--out", str(tmp_path / "states")]) == 0
    assert load_maigdt(tmp_path / "states" / "policy.safetensors")[0].config.action_tokens is False
    dt = ["train", "dt", "--dataset", str(datasets[0]), "--no-action-tokens", "--out", str(tmp_path / "dt")]
    assert main(dt) == 2  # MAIGDT's option only


def test_a_finished_run_extended_equals_a_longer_run(datasets, tmp_path, capsys):
    learner = LEARNER_CFGS["maigdt"]
    longer = train_offline(learner, _cfg(steps=6), [datasets[0]], tmp_path / "six", reference=REFERENCE,
                           progress=False)
    train_offline(learner, _cfg(steps=4), [datasets[0]], tmp_path / "four", reference=REFERENCE, progress=False)
    with pytest.raises(ValueError, match=r"extend_to must be an integer in \[4, 1e9\)"):
        train_offline(None, None, None, tmp_path / "four", resume=True, progress=False, extend_to=3)
    assert main(["train", "maigdt", "--resume", str(tmp_path / "four"), "--steps", "3"]) == 2
    assert r"must be an integer in [4, 1e9)" in capsys.readouterr().err
    assert main(["train", "maigdt", "--resume", str(tmp_path / "four"), "--steps", "6", "--quiet"]) == 0
    _, meta = load_checkpoint(tmp_path / "four" / "checkpoint.safetensors", offline_module.CHECKPOINT_KIND)
    assert comparable(meta["rows"]) == comparable(longer)
    assert json.loads((tmp_path / "four" / "config.json").read_text())["offline"]["steps"] == 6
    a, _ = load_checkpoint(tmp_path / "six" / "policy.safetensors", "maigdt")
    b, _ = load_checkpoint(tmp_path / "four" / "policy.safetensors", "maigdt")
    assert_same_arrays(a, b)
    # Settings other than the budget stay refused on resume.
    assert main(["train", "maigdt", "--resume", str(tmp_path / "four"), "--seed", "3"]) == 2
    assert "--steps TOTAL" in capsys.readouterr().err
    # A run stopped off its evaluation grid (3 steps, evaluations every 2) does not extend.
    train_offline(learner, _cfg(steps=3), [datasets[0]], tmp_path / "three", reference=REFERENCE, progress=False)
    with pytest.raises(ValueError, match="off its evaluation grid"):
        train_offline(None, None, None, tmp_path / "three", resume=True, progress=False, extend_to=6)
    assert main(["train", "maigdt", "--resume", str(tmp_path / "three"), "--steps", "6"]) == 2  # before any work
    assert "off its evaluation grid" in capsys.readouterr().err


def test_an_unfinished_run_extended_and_cut_again_keeps_its_new_budget(datasets, tmp_path, monkeypatch):
    learner = LEARNER_CFGS["maigdt"]
    longer = train_offline(learner, _cfg(steps=6), [datasets[0]], tmp_path / "six", reference=REFERENCE,
                           progress=False)
    real_save, calls = offline_module.save_checkpoint, []

    def save_then_interrupt(*args, **kwargs):
        real_save(*args, **kwargs)
        calls.append(1)
        if len(calls) in (1, 2):  # at step 2 of 4; then, extended, right after the extension's own save
            raise KeyboardInterrupt
    monkeypatch.setattr(offline_module, "save_checkpoint", save_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        train_offline(learner, _cfg(steps=4), [datasets[0]], tmp_path / "cut", reference=REFERENCE, progress=False)
    with pytest.raises(KeyboardInterrupt):  # cut before a step of the extension is trained
        train_offline(None, None, None, tmp_path / "cut", resume=True, progress=False, extend_to=6)
    monkeypatch.setattr(offline_module, "save_checkpoint", real_save)
    _, meta = load_checkpoint(tmp_path / "cut" / "checkpoint.safetensors", offline_module.CHECKPOINT_KIND)
    assert meta["config"]["offline"]["steps"] == 6  # a plain resume now goes to 6, not to the old 4
    rows = train_offline(None, None, None, tmp_path / "cut", resume=True, progress=False)
    assert comparable(rows) == comparable(longer)


def test_the_log_shows_every_evaluation_before_the_next_checkpoint(datasets, tmp_path, monkeypatch):
    """Experiments checkpoint every 5000 steps and evaluate every 1000: the log and curve follow the
    evaluations, so a run's progress is visible (and a crash at a checkpoint leaves them)."""
    def crash(self, out):
        raise RuntimeError("stopped at the checkpoint")
    monkeypatch.setattr(offline_module._OfflineRun, "write_outputs", crash)
    with pytest.raises(RuntimeError, match="stopped at the checkpoint"):
        train_offline(LEARNER_CFGS["maigdt"], _cfg(steps=6, checkpoint_every=6), [datasets[0]], tmp_path / "r",
                      reference=REFERENCE, progress=False)
    with open(tmp_path / "r" / "log.csv") as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [2, 4]
    assert (tmp_path / "r" / "curve.png").is_file() and not (tmp_path / "r" / "checkpoint.safetensors").exists()


@pytest.mark.parametrize("algorithm", ["dt", "cql"])
def test_cli_trains_shows_its_progress_and_extends_a_run(algorithm, datasets, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--steps", "2", "--eval-every", "2", "--checkpoint-every", "2", "--eval-episodes", "1", "--nominal"]
    assert main(["train", algorithm, "--dataset", str(datasets[0]), *args, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"{algorithm} N=2 seed 0" in err and "2/2" in err  # the progress bar, to its end
    for name in ("log.csv", "curve.png", "policy.safetensors", "checkpoint.safetensors", "config.json"):
        assert (out / name).is_file(), name
    # --resume with a larger --steps trains the same run on, from its step 2, to the new total.
    assert main(["train", algorithm, "--resume", str(out), "--steps", "4"]) == 0
    assert "4/4" in capsys.readouterr().err
    with open(out / "log.csv") as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [2, 4]
    make_policy(f"{algorithm}:{out}")  # the front door loads what the command wrote


def test_a_run_resumed_at_another_checkpoint_interval_ends_as_the_uninterrupted_run(datasets, tmp_path, monkeypatch,
                                                                                    capsys):
    """How often the state is saved is not a setting of the run: an experiment that now saves every
    evaluation goes on with a folder that saved less often, and the run ends where it would have."""
    from fisher.learn.offline import finished_rows, train_offline_to_end
    learner, files = LEARNER_CFGS["maigdt"], [datasets[0]]
    full = train_offline(learner, _cfg(steps=8, checkpoint_every=4), files, tmp_path / "full", reference=REFERENCE,
                         progress=False)
    real_save, saved_at = offline_module.save_checkpoint, []

    def save_then_interrupt(path, arrays, meta):
        real_save(path, arrays, meta)
        raise KeyboardInterrupt
    monkeypatch.setattr(offline_module, "save_checkpoint", save_then_interrupt)
    with pytest.raises(KeyboardInterrupt):  # stopped at its first checkpoint, step 4 of 8
        train_offline(learner, _cfg(steps=8, checkpoint_every=4), files, tmp_path / "run", reference=REFERENCE,
                      progress=False)

    def recording_save(path, arrays, meta):
        saved_at.append((meta["counters"]["steps"], meta["config"]["offline"]["checkpoint_every"]))
        return real_save(path, arrays, meta)
    monkeypatch.setattr(offline_module, "save_checkpoint", recording_save)
    rows = train_offline_to_end(learner, _cfg(steps=8, checkpoint_every=2), files, tmp_path / "run", REFERENCE)
    assert comparable(rows) == comparable(full)
    # The new interval is recorded at once, then used: saves at steps 4 (the record), 6 and 8.
    assert saved_at == [(4, 2), (6, 2), (8, 2)]
    assert json.loads((tmp_path / "run" / "config.json").read_text())["offline"]["checkpoint_every"] == 2
    # Either interval reads the finished run back; other settings still do not.
    for every in (2, 4):
        assert comparable(finished_rows(tmp_path / "run", learner, _cfg(steps=8, checkpoint_every=every))) == \
            comparable(full)
    assert finished_rows(tmp_path / "run", learner, _cfg(steps=8, checkpoint_every=2, eval_every=1)) is None
    with pytest.raises(ValueError, match="checkpoint_every continues a run"):
        train_offline(learner, _cfg(), files, tmp_path / "new", reference=REFERENCE, progress=False,
                      checkpoint_every=2)
    with pytest.raises(ValueError, match=r"checkpoint_every \(3\) must be a multiple of eval_every \(2\)"):
        train_offline(None, None, None, tmp_path / "run", resume=True, progress=False, checkpoint_every=3)
    # The command line: --checkpoint-every on --resume, checked against the run's evaluation interval.
    assert main(["train", "maigdt", "--resume", str(tmp_path / "run"), "--checkpoint-every", "3"]) == 2
    assert "multiple of the run's evaluation interval (2 steps)" in capsys.readouterr().err
    assert main(["train", "maigdt", "--resume", str(tmp_path / "run"), "--steps", "10", "--checkpoint-every", "4",
                 "--quiet"]) == 0
    _, meta = load_checkpoint(tmp_path / "run" / "checkpoint.safetensors", offline_module.CHECKPOINT_KIND)
    assert meta["config"]["offline"]["checkpoint_every"] == 4 and meta["counters"]["steps"] == 10


def test_a_maigdt_run_started_from_a_model_file_fine_tunes_it_and_resumes(datasets, tmp_path, monkeypatch):
    """--init: the run's step 0 is the file's model (weights and scaler), trained on the given data
    from there; the file is checked by digest on resume, and a model of another config is refused."""
    from fisher.learn.maigdt import MAIGDTLearner
    base_cfg = LEARNER_CFGS["maigdt"]
    train_offline(base_cfg, _cfg(steps=2), [datasets[1]], tmp_path / "base", reference=REFERENCE, progress=False)
    init = tmp_path / "base" / "policy.safetensors"
    base, _ = load_maigdt(init)
    learner_cfg = MAIGDTOfflineConfig(base_cfg.model, init=str(init))
    ds = [load_dataset(p) for p in datasets]
    env_cfg = _cfg().env_config()
    low, high = env_cfg.limits.box()
    start = MAIGDTLearner.from_datasets(learner_cfg, ds, 2, env_cfg.obs_dim(2), low, high, "1")
    fresh = MAIGDTLearner.from_datasets(base_cfg, ds, 2, env_cfg.obs_dim(2), low, high, "1")
    for name, value in base.state_dict().items():  # the file's weights and scaler (base saw only b.npz) ...
        torch.testing.assert_close(start.model.state_dict()[name], value, rtol=0, atol=0, msg=name)
    assert not torch.equal(fresh.model.obs_mean, base.obs_mean)  # ... not the scaler of these datasets
    assert start.updates == 0 and start.model.training
    assert start.summary()["init"]["sha256"] == offline_module.file_digest(init)

    full = train_offline(learner_cfg, _cfg(), list(datasets), tmp_path / "full", reference=REFERENCE, progress=False)
    tuned, _ = load_maigdt(tmp_path / "full" / "policy.safetensors")
    assert tuned.updates == 4
    assert not torch.equal(tuned.action_head.weight, base.action_head.weight)  # it trained
    torch.testing.assert_close(tuned.obs_std, base.obs_std, rtol=0, atol=0)  # on the file's scaler
    derived = json.loads((tmp_path / "full" / "config.json").read_text())["derived"]
    assert derived["init"]["sha256"] == offline_module.file_digest(init)
    resumed = interrupted_then_resumed(
        monkeypatch, offline_module,
        lambda: train_offline(learner_cfg, _cfg(), list(datasets), tmp_path / "cut", reference=REFERENCE,
                              progress=False),
        lambda: train_offline(None, None, None, tmp_path / "cut", resume=True, progress=False))
    assert comparable(resumed) == comparable(full)
    assert_same_arrays(load_checkpoint(tmp_path / "full" / "policy.safetensors", "maigdt")[0],
                       load_checkpoint(tmp_path / "cut" / "policy.safetensors", "maigdt")[0])

    # The initial model moved: the run goes on from its new place and ends as it would have.
    import dataclasses
    import shutil
    monkeypatch.setattr(offline_module, "save_checkpoint", _save_then_interrupt(offline_module.save_checkpoint))
    with pytest.raises(KeyboardInterrupt):
        train_offline(learner_cfg, _cfg(), list(datasets), tmp_path / "moved", reference=REFERENCE, progress=False)
    with pytest.raises(KeyboardInterrupt):
        train_offline(learner_cfg, _cfg(), list(datasets), tmp_path / "cut2", reference=REFERENCE, progress=False)
    monkeypatch.undo()
    elsewhere = shutil.copy(init, tmp_path / "elsewhere.safetensors")
    init.rename(tmp_path / "gone.safetensors")
    with pytest.raises(ValueError, match=r"init file .* is not there.*--init FILE"):
        train_offline(None, None, None, tmp_path / "moved", resume=True, progress=False)
    rows = train_offline(dataclasses.replace(learner_cfg, init=str(elsewhere)), None, None, tmp_path / "moved",
                         resume=True, progress=False)
    assert comparable(rows) == comparable(full)
    # Another file at the init's place: refused on resume and on reading a finished run back, by content.
    shutil.copy(tmp_path / "full" / "policy.safetensors", init)
    with pytest.raises(ValueError, match="data changed since it began"):
        train_offline(None, None, None, tmp_path / "cut2", resume=True, progress=False)
    with pytest.raises(ValueError, match="did not start from the model"):
        offline_module.train_offline_to_end(learner_cfg, _cfg(), list(datasets), tmp_path / "full", REFERENCE)
    (tmp_path / "gone.safetensors").replace(init)  # the file it started from: read back
    assert comparable(offline_module.train_offline_to_end(learner_cfg, _cfg(), list(datasets), tmp_path / "full",
                                                          REFERENCE)) == comparable(full)
    # A model of another config, N, or no file: refused before any training.
    other = MAIGDTOfflineConfig(MAIGDTConfig(z_dim=8, **TINY), init=str(init))
    with pytest.raises(ValueError, match=r"init .*another config.*z_dim"):
        train_offline(other, _cfg(), list(datasets), tmp_path / "other", reference=REFERENCE, progress=False)
    with pytest.raises(ValueError, match="no such MAIGDT policy file"):
        train_offline(MAIGDTOfflineConfig(base_cfg.model, init=str(tmp_path / "none")), _cfg(), list(datasets),
                      tmp_path / "none_run", reference=REFERENCE, progress=False)
    with pytest.raises(ValueError, match="N = 2"):
        from fisher.learn.maigdt import initial_model
        initial_model(init, base_cfg.model, 3, env_cfg.obs_dim(3), low, high)


def _save_then_interrupt(real_save):
    def save(*args, **kwargs):
        real_save(*args, **kwargs)
        raise KeyboardInterrupt
    return save


def test_cli_init_takes_the_files_config_and_refuses_a_contradiction(datasets, tmp_path, capsys):
    common = ["--steps", "2", "--eval-every", "2", "--checkpoint-every", "2", "--eval-episodes", "1", "--nominal",
              "--quiet"]
    assert main(["train", "maigdt", "--dataset", str(datasets[1]), "--no-action-tokens", "--history-weight", "0.5",
                 *common, "--out", str(tmp_path / "base")]) == 0
    init = str(tmp_path / "base" / "policy.safetensors")
    assert main(["train", "maigdt", "--dataset", str(datasets[0]), "--init", init, *common,
                 "--out", str(tmp_path / "tuned")]) == 0
    assert "starting from the model of" in capsys.readouterr().out
    model, _ = load_maigdt(tmp_path / "tuned" / "policy.safetensors")
    assert model.config == load_maigdt(init)[0].config  # the file's config, not the paper's defaults
    assert model.config.action_tokens is False and model.config.history_weight == 0.5
    doc = json.loads((tmp_path / "tuned" / "config.json").read_text())
    assert doc["learner"]["init"] == init and doc["derived"]["init"]["sha256"]
    # An option that contradicts the file, a missing file, another learner: refused, nothing written.
    for argv, says in ((["--init", init, "--history-weight", "1"], "another config"),
                       (["--init", str(tmp_path / "none.safetensors")], "no such MAIGDT policy file"),
                       (["--init", str(datasets[0])], "--init")):
        out = tmp_path / "refused"
        assert main(["train", "maigdt", "--dataset", str(datasets[0]), *argv, *common, "--out", str(out)]) == 2
        assert says in capsys.readouterr().err and not out.exists()
    assert main(["train", "dt", "--dataset", str(datasets[0]), "--init", init, "--out", str(tmp_path / "dt")]) == 2
    # On resume, --init relocates the file of a run that has one, and only then.
    assert main(["train", "maigdt", "--resume", str(tmp_path / "base"), "--init", init]) == 2
    assert "started from a fresh model" in capsys.readouterr().err
    moved = tmp_path / "moved.safetensors"
    (tmp_path / "base" / "policy.safetensors").rename(moved)
    assert main(["train", "maigdt", "--resume", str(tmp_path / "tuned"), "--steps", "4", "--quiet"]) == 2
    assert "--init FILE" in capsys.readouterr().err
    assert main(["train", "maigdt", "--resume", str(tmp_path / "tuned"), "--init", str(moved), "--steps", "4",
                 "--quiet"]) == 0
    assert json.loads((tmp_path / "tuned" / "config.json").read_text())["offline"]["steps"] == 4
