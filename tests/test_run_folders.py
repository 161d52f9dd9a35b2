"""Run and experiment folders: what is read back must be what was asked for, and nothing else
is touched.  Also the options `fisher train` refuses, and the checks on seeds and references."""
from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.cli import main
from fisher.data.dataset import load_dataset, record_dataset
from fisher.experiments.folder import STAMP_FILE, check_folder, stamp_folder
from fisher.experiments.pipeline import PipelineConfig
from fisher.experiments.reproduce import folder_settings
from fisher.learn.discriminator import DiscriminatorConfig
from fisher.learn.evaluate import NormalisedReward, batch_returns
from fisher.learn.madac import MADACConfig
from fisher.learn.rl_tracker import RLTrackerTrainConfig, train_rl_tracker
from fisher.learn.runfiles import MAX_RUN_SEED, clear_unstarted_run, from_dict
from fisher.learn.sac import SACConfig
from fisher.learn.train import TrainConfig, check_demos, train, train_to_end
from fisher.sim.config import config_with_overrides

REFERENCE = NormalisedReward(random=-3000.0, expert=-50.0)


class Straight:
    name = "straight"

    def reset(self, env):
        self.n = env.n_agents

    def act(self, obs, world):
        return np.tile([1.5, 0.0], (self.n, 1))


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "straight.npz"
    record_dataset(make_env("1", 2, sim="sim2"), Straight(), [0, 1], scenario="1", expert="pursuit",
                   randomize=False, path=path, progress=False)
    return path


def _tiny(**kw):
    learner = MADACConfig(sac=SACConfig(hidden=8, batch_size=16), disc=DiscriminatorConfig(hidden=8))
    cfg = TrainConfig(**dict(dict(episodes=1, n_envs=2, warmup_steps=100, updates_per_step=1, eval_every=1,
                                  checkpoint_every=1, eval_episodes=1, randomize=False), **kw))
    return learner, cfg


@pytest.fixture(scope="module")
def finished_run(demos, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    learner, cfg = _tiny()
    rows = train(learner, cfg, demos, out, reference=REFERENCE, progress=False)
    return out, rows


def test_train_to_end_reads_back_its_own_run_and_refuses_one_of_other_settings(demos, finished_run):
    out, rows = finished_run
    learner, cfg = _tiny()
    before = (out / "checkpoint.safetensors").stat().st_mtime_ns
    assert train_to_end(learner, cfg, demos, out, REFERENCE) == rows  # read back, not trained again
    assert (out / "checkpoint.safetensors").stat().st_mtime_ns == before
    for other in (_tiny(episodes=2), (dataclasses.replace(learner, bc_weight=0.4), cfg)):
        with pytest.raises(ValueError, match="other settings") as err:
            train_to_end(*other, demos, out, REFERENCE)
        assert "episodes: stored 1, asked 2" in str(err.value) or "bc_weight: stored 0.0, asked 0.4" in str(err.value)
    assert (out / "checkpoint.safetensors").stat().st_mtime_ns == before


def test_an_unstarted_run_folder_is_cleared_only_if_it_holds_run_files(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    (run / ".log.csv.ab12cd34.tmp").write_text("half")
    clear_unstarted_run(run)
    assert run.is_dir() and not any(run.iterdir())
    (run / "thesis.tex").write_text("keep me")
    with pytest.raises(ValueError, match="thesis.tex"):
        clear_unstarted_run(run)
    assert (run / "thesis.tex").read_text() == "keep me"


def test_an_experiment_folder_refuses_other_settings_before_any_work(tmp_path, capsys):
    out = tmp_path / "fig6"
    out.mkdir()
    stamp_folder(out, folder_settings(quick=True))
    stamp_folder(out, folder_settings(quick=True))  # the same settings: continued
    with pytest.raises(ValueError, match="quick: stored True, asked False"):
        check_folder(out, folder_settings(quick=False))
    for argv in (["reproduce", "fig6", "--out", str(out)], ["reproduce", "fig6", "--quick", "--episodes", "5",
                                                             "--out", str(out)],
                 ["reproduce", "fig8", "--quick", "--out", str(out)]):  # stage 2's quick sources train 1 episode
        assert main(argv + ["--quiet"]) == 2, argv
        assert "other settings" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [STAMP_FILE]

    pipe = tmp_path / "pipe"
    pipe.mkdir()
    stamp_folder(pipe, PipelineConfig(quick=True).folder_settings())
    assert main(["pipeline", "--out", str(pipe), "--quiet"]) == 2
    assert "quick" in capsys.readouterr().err
    assert sorted(p.name for p in pipe.iterdir()) == [STAMP_FILE]


def test_cli_train_refuses_options_the_learner_or_a_resumed_run_does_not_read(finished_run, demos, tmp_path,
                                                                              capsys):
    run, _ = finished_run
    cases = [
        (["train", "dt", "--dataset", str(demos), "--grad-penalty", "2", "--out", str(tmp_path / "a")],
         "--grad-penalty: not an option of dt"),
        (["train", "gail-ppo", "--demos", str(demos), "--warmup-steps", "10", "--out", str(tmp_path / "b")],
         "--warmup-steps"),
        (["train", "madac", "--demos", str(demos), "--reward-setting", "split", "--out", str(tmp_path / "c")],
         "--reward-setting"),
        (["train", "madac", "--resume", str(run), "--episodes", "300"], "--episodes: a resumed run keeps"),
        (["train", "madac", "--resume", str(run), "--bc-weight", "0.4", "--threads", "2"], "--bc-weight, --threads"),
        (["train", "madac", "--demos", str(demos), "--eval-every", "4", "--checkpoint-every", "10",
          "--out", str(tmp_path / "e")], "--checkpoint-every (10) must be a multiple of --eval-every (4)"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv
    with pytest.raises(SystemExit) as err:  # argparse: a seed whose env seeds would not fit
        main(["train", "madac", "--demos", str(demos), "--seed", str(MAX_RUN_SEED + 1), "--out", str(tmp_path / "d")])
    assert err.value.code == 2 and "--seed must be an integer in [0, " in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_checkpoints_default_to_the_first_multiple_of_the_evaluation_interval():
    from fisher.cli import _check_eval_checkpoint
    for eval_every, default_eval, start, expected in ((None, 10, 10, (10, 10)), (20, 10, 10, (20, 20)),
                                                      (3, 10, 10, (3, 12)), (3000, 1000, 5000, (3000, 6000))):
        args = argparse.Namespace(eval_every=eval_every, checkpoint_every=None)
        _check_eval_checkpoint(args, default_eval, start)
        assert (args.eval_every, args.checkpoint_every) == expected


def test_a_run_seed_is_bounded_so_its_env_seeds_fit():
    TrainConfig(seed=MAX_RUN_SEED)
    env_seed = TrainConfig(seed=MAX_RUN_SEED).train_seed(10 ** 5)
    from fisher.sim.batch import MAX_SEED
    assert env_seed < MAX_SEED
    for make in (TrainConfig, RLTrackerTrainConfig):
        with pytest.raises(ValueError, match=r"\.seed must be an integer in \[0, "):
            make(seed=MAX_RUN_SEED + 1)


def test_evaluation_leaves_torchs_global_rng_alone():
    draws = []

    def noisy_act(obs):  # a policy that samples, as a squashed Gaussian does
        draws.append(torch.randn(1).item())
        return np.tile([1.0, 0.0], obs.shape[:2] + (1,))

    torch.manual_seed(0)
    state = torch.get_rng_state().clone()
    batch_returns(noisy_act, "1", 2, config_with_overrides("sim2", {"randomize": False}), [100000])
    assert len(draws) > 10 and len(set(draws)) > 1
    assert torch.equal(torch.get_rng_state(), state)


def test_a_reference_of_other_seeds_and_demonstrations_on_evaluation_seeds_are_refused(demos, tmp_path):
    learner, cfg = _tiny()
    other = NormalisedReward(-3000.0, -50.0, seeds=[100001])
    with pytest.raises(ValueError, match="measured on seeds 100001"):
        train(learner, cfg, demos, tmp_path / "x", reference=other, progress=False)
    assert not (tmp_path / "x").exists()
    NormalisedReward(-3000.0, -50.0, seeds=list(cfg.eval_seeds())).check_seeds(cfg.eval_seeds())

    leaky = tmp_path / "leaky.npz"
    record_dataset(make_env("1", 2, sim="sim2"), Straight(), [cfg.eval_seed], scenario="1", expert="pursuit",
                   randomize=False, path=leaky, progress=False)
    with pytest.raises(ValueError, match="evaluation seeds"):
        check_demos(load_dataset(leaky), cfg)
    check_demos(load_dataset(demos), cfg)
    check_demos(load_dataset(leaky), dataclasses.replace(cfg, eval_seed=200000))


@dataclass(frozen=True)
class Inner:
    sizes: tuple[int, ...] = (1, 2)


@dataclass(frozen=True)
class Outer:
    inner: Inner = Inner()
    name: str = "x"


def test_configs_read_back_from_json_with_their_tuples():
    doc = json.loads(json.dumps(dataclasses.asdict(Outer(Inner((3, 4)), "y"))))
    assert from_dict(Outer, doc) == Outer(Inner((3, 4)), "y")


def test_the_rl_tracker_refuses_to_overwrite_a_run(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "log.csv").write_text("old")
    with pytest.raises(ValueError, match="not empty"):
        train_rl_tracker(tmp_path / "run", RLTrackerTrainConfig(steps=10, warmup_steps=10), progress=False)
    assert (tmp_path / "run" / "log.csv").read_text() == "old"


def test_a_maigdt_run_refuses_to_resume_on_another_conditioning_demonstration(demos, tmp_path):
    from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
    from fisher.learn.offline import OfflineConfig, train_offline
    demo = tmp_path / "demo.npz"
    record_dataset(make_env("1", 2, sim="sim2"), Straight(), [3], scenario="1", expert="pursuit", randomize=False,
                   path=demo, progress=False)
    learner = MAIGDTOfflineConfig(MAIGDTConfig(z_dim=4, context=4, layers=1, heads=1, embed=16, batch_size=8),
                                  demo=str(demo))
    cfg = OfflineConfig(steps=2, eval_every=2, checkpoint_every=2, eval_episodes=1, randomize=False)
    train_offline(learner, cfg, [demos], tmp_path / "run", reference=REFERENCE, progress=False)
    train_offline(None, None, None, tmp_path / "run", resume=True, progress=False)  # unchanged: fine
    record_dataset(make_env("1", 2, sim="sim2"), Straight(), [4], scenario="1", expert="pursuit", randomize=False,
                   path=demo, progress=False)  # the same file name, another episode
    with pytest.raises(ValueError, match="data changed"):
        train_offline(None, None, None, tmp_path / "run", resume=True, progress=False)


def test_the_bc_term_reaches_the_madac_runs_of_every_experiment_and_only_them():
    from fisher.experiments import stage2
    from fisher.experiments.reproduce import _configs, plan
    fig6 = plan("fig6", bc_weight=0.4)
    for spec in fig6:
        learner, _ = _configs(spec)
        assert getattr(learner, "bc_weight", 0.0) == (0.4 if spec.algorithm in ("madac", "maidac") else 0.0)
        assert spec.name.endswith("_bcw0.4") == (spec.algorithm in ("madac", "maidac"))
    assert {s.name for s in plan("fig6")}.isdisjoint({s.name for s in fig6 if s.algorithm != "gail-ppo"})
    t2 = stage2.plan("table2", bc_weight=0.4)
    for spec in t2.sources:
        assert spec.bc_weight == (0.4 if spec.algorithm == "madac" else 0.0)
        assert getattr(_configs(spec)[0], "bc_weight", 0.0) == spec.bc_weight
    with pytest.raises(ValueError, match="bc_weight must be a number"):
        plan("fig6", bc_weight=-1.0)
    assert folder_settings(False, bc_weight=0.4) != folder_settings(False)
