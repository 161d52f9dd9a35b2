"""MADAC end to end on quick settings: it imitates a synthetic expert, resumes exactly, refuses bad input."""
import json

import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.cli import main
from fisher.data.dataset import load_dataset, record_dataset
from fisher.learn import train as train_module
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.discriminator import DiscriminatorConfig
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.madac import MADACConfig
from fisher.learn.policy import load_policy
from fisher.learn.sac import SACConfig
from fisher.learn.train import TrainConfig, train
from fisher.policies import make_policy
from fisher.sim.record import read_npz
from resume_check import assert_same_arrays, comparable, interrupted_then_resumed

REFERENCE = NormalisedReward(random=-3000.0, expert=-50.0)
EXPERT_ACTION = [2.0, -0.5]  # far from the action box's centre [1.2, 0], where an untrained actor starts


class ConstantPolicy:
    """A synthetic expert: every AUV commands the same (v, w)."""

    name = "constant"

    def __init__(self, action):
        self.action = np.asarray(action, float)

    def reset(self, env):
        self.n = env.n_agents

    def act(self, obs, world):
        return np.tile(self.action, (self.n, 1))


@pytest.fixture(scope="module")
def constant_demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "constant.npz"
    record_dataset(make_env("1", 2, sim="sim2"), ConstantPolicy(EXPERT_ACTION), [0, 1], scenario="1", expert="pursuit",
                   randomize=False, path=path, progress=False)
    return path


def _quick(hidden=32, batch=64, lr=3e-4, gamma=0.99, alpha=1.0, disc_kw=None, **train_kw):
    learner = MADACConfig(sac=SACConfig(hidden=hidden, batch_size=batch, lr=lr, gamma=gamma, initial_alpha=alpha),
                          disc=DiscriminatorConfig(hidden=hidden, lr=lr, **(disc_kw or {})))
    kw = dict(episodes=4, n_envs=4, warmup_steps=200, updates_per_step=1, eval_every=2, checkpoint_every=2,
              eval_episodes=1, randomize=False)
    kw.update(train_kw)
    return learner, TrainConfig(**kw)


@pytest.mark.parametrize("centralised", [True, False], ids=["madac", "maidac"])
def test_madac_recovers_a_synthetic_experts_actions(constant_demos, tmp_path, centralised):
    # MAIDAC (centralised=False) is the same loop with one D_i(s_i, a_i) per AUV: it must learn the same.
    torch.manual_seed(0)
    # With gamma = 0 the critic learns D's reward itself, so the actor's optimum is the action
    # where D rates the expert most likely: the expert's own.  (With gamma > 0 the learner also
    # trades actions for the states they lead to, and need not copy a per-step action exactly.)
    # The machinery is the full one: D -> reward -> twin critics -> actor, absorbing states and all.
    # This synthetic expert loses the target after ~140 steps, so its own data end in the absorbing
    # state: D reads it with DAC's plain indicator (the default x10 is for experts that never fail;
    # with it the turn-rate error here is 0.32 instead of 0.17).
    learner, cfg = _quick(lr=1e-3, gamma=0.0, alpha=0.05, episodes=16, updates_per_step=4, eval_every=16,
                          checkpoint_every=16, disc_kw={"absorbing_indicator": 1.0, "centralised": centralised})
    train(learner, cfg, constant_demos, tmp_path / "run", reference=REFERENCE, progress=False)
    policy = load_policy(tmp_path / "run")
    policy.reset(make_env("1", 2, sim="sim2"))
    # The learned (deterministic) actions on every state the expert visited.
    states = np.concatenate([r.extras["observations"][:-1] for r in load_dataset(constant_demos).episodes])
    acts = np.stack([policy.act(o, None) for o in states[::5]])
    err = np.median(np.abs(acts - EXPERT_ACTION), axis=(0, 1))  # (speed, turn rate)
    # The untrained actor's error, on the same states, for scale.
    for p in policy.actor.parameters():
        p.data.normal_(0, 0.1)
    untrained = np.median(np.abs(np.stack([policy.act(o, None) for o in states[::5]]) - EXPERT_ACTION), axis=(0, 1))
    assert np.all(untrained > [0.6, 0.3]), untrained
    assert np.all(err < 0.5 * untrained), (err, untrained)


def _stopped_part_way(run, episodes):
    _, meta = load_checkpoint(run / "checkpoint.safetensors", "training")
    assert meta["counters"]["episodes"] < episodes


@pytest.mark.parametrize("centralised", [True, False], ids=["madac", "maidac"])
def test_resume_equals_uninterrupted(constant_demos, tmp_path, monkeypatch, centralised):
    learner, cfg = _quick(hidden=16, batch=32, disc_kw={"centralised": centralised})
    full = train(learner, cfg, constant_demos, tmp_path / "full", reference=REFERENCE, progress=False)
    resumed = interrupted_then_resumed(
        monkeypatch, train_module,
        lambda: train(learner, cfg, constant_demos, tmp_path / "cut", reference=REFERENCE, progress=False),
        lambda: train(None, None, None, tmp_path / "cut", resume=True, progress=False),
        at_cut=lambda: _stopped_part_way(tmp_path / "cut", cfg.episodes))
    assert comparable(resumed) == comparable(full)
    a, meta = load_checkpoint(tmp_path / "full" / "policy.safetensors", "policy")
    b, _ = load_checkpoint(tmp_path / "cut" / "policy.safetensors", "policy")
    assert meta["algorithm"] == ("madac" if centralised else "maidac")
    assert_same_arrays(a, b)


def _written_again(src, dest, change):
    """``src``'s arrays with ``change(arrays)`` applied, written to ``dest`` (as a later recording would)."""
    arrays = read_npz(src, "dataset")
    change(arrays)
    np.savez_compressed(dest, **arrays)
    return dest


def _restamped(arrays):
    meta = json.loads(str(arrays["metadata"]))
    arrays["metadata"] = np.array(json.dumps(dict(meta, created_utc="2031-01-01T00:00:00+00:00")), dtype=np.str_)


def test_resume_takes_the_demonstrations_recorded_again_and_refuses_other_ones(constant_demos, tmp_path, monkeypatch):
    # A new checkout records the demonstrations again: the same episodes, another time stamp.
    again = _written_again(constant_demos, tmp_path / "again.npz", _restamped)
    assert again.read_bytes() != constant_demos.read_bytes()
    other = _written_again(constant_demos, tmp_path / "other.npz",
                           lambda a: a.__setitem__("ep00000__actions", a["ep00000__actions"] + 0.1))
    learner, cfg = _quick(hidden=16, batch=32)
    run = tmp_path / "cut"

    def resume_with_other_then_again():
        with pytest.raises(ValueError, match="are not there; if they moved, give their new place"):
            train(None, None, tmp_path / "moved.npz", run, resume=True, progress=False)
        with pytest.raises(ValueError, match="not the demonstrations this run was trained on"):
            train(None, None, other, run, resume=True, progress=False)
        return train(None, None, again, run, resume=True, progress=False)

    rows = interrupted_then_resumed(
        monkeypatch, train_module,
        lambda: train(learner, cfg, constant_demos, run, reference=REFERENCE, progress=False),
        resume_with_other_then_again, at_cut=lambda: _stopped_part_way(run, cfg.episodes))
    assert rows[-1]["episode"] == cfg.episodes
    _, meta = load_checkpoint(run / "checkpoint.safetensors", "training")
    assert meta["demos"]["path"] == str(again.resolve())


def test_a_run_folder_is_not_overwritten_and_demos_must_match(constant_demos, tmp_path):
    learner, cfg = _quick(hidden=16, batch=32, episodes=2, eval_every=2)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("keep me")
    with pytest.raises(ValueError, match="not empty"):
        train(learner, cfg, constant_demos, tmp_path / "taken", reference=REFERENCE, progress=False)
    assert (tmp_path / "taken" / "x").read_text() == "keep me"
    _, cfg3 = _quick(hidden=16, batch=32, n_agents=3)
    with pytest.raises(ValueError, match="demonstrations: 2 AUVs"):
        train(learner, cfg3, constant_demos, tmp_path / "n3", reference=REFERENCE, progress=False)


def test_cli_train_refuses_bad_input_before_any_work(constant_demos, tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "f").write_text("x")
    cases = [
        (["train", "madac", "--demos", str(constant_demos), "--out", str(tmp_path / "full")], "not empty"),
        (["train", "madac", "--demos", str(constant_demos), "--agents", "3", "--out", str(tmp_path / "a")], "2 AUVs"),
        (["train", "madac", "--demos", str(tmp_path / "none.npz"), "--out", str(tmp_path / "b")], "none.npz"),
        (["train", "madac", "--resume", str(tmp_path / "full")], "checkpoint"),
        (["train", "madac", "--out", str(tmp_path / "c")], "--demos"),
        (["train", "sac-ctde", "--demos", str(constant_demos), "--out", str(tmp_path / "e")], "--demos"),
        (["train", "sac-ctde", "--bc-steps", "10", "--out", str(tmp_path / "f")], "--bc-steps"),
        (["train", "sac-ctde", "--bc-weight", "0.4", "--out", str(tmp_path / "g")], "--bc-weight"),
        (["train", "gail-ppo", "--demos", str(constant_demos), "--critics", "centralised", "--out",
          str(tmp_path / "h")], "--critics"),
        (["simulate", "--policy", f"madac:{tmp_path / 'nothing'}", "--out", str(tmp_path / "d")], "madac"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]


def test_a_trained_policy_runs_through_the_cli_like_an_expert(constant_demos, tmp_path):
    learner, cfg = _quick(hidden=16, batch=32, episodes=2, eval_every=2, checkpoint_every=2)
    train(learner, cfg, constant_demos, tmp_path / "run", reference=REFERENCE, progress=False)
    assert make_policy(f"madac:{tmp_path / 'run'}").name.startswith("madac:")
    assert main(["compare", "--scenario", "1", "--agents", "2", "--controllers", f"pursuit,madac:{tmp_path / 'run'}",
                 "--episodes", "1", "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    rows = (tmp_path / "cmp" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[2].startswith("madac:")


def test_behaviour_cloning_warm_start_fits_the_expert_actions(constant_demos):
    from fisher.learn.buffers import ObservationScaler, ReplayBuffer
    from fisher.learn.madac import MADAC
    torch.manual_seed(0)
    ds = load_dataset(constant_demos)
    obs = np.concatenate([r.extras["observations"] for r in ds.episodes])
    learner = MADAC(2, 12, [0.0, -1.0], [2.4, 1.0], ObservationScaler.fit(obs),
                    MADACConfig(sac=SACConfig(hidden=32, batch_size=64, lr=1e-3)))
    expert = ReplayBuffer(20_000, 2, 12, [0.0, -1.0], [2.4, 1.0])
    expert.add_dataset(ds)
    before = np.abs(learner.act(obs[::7], deterministic=True) - EXPERT_ACTION).max()
    learner.behaviour_cloning(expert, 500)
    after = np.abs(learner.act(obs[::7], deterministic=True) - EXPERT_ACTION).max()
    assert before > 0.5 and after < 0.05, (before, after)


def test_maidac_trains_decentralised_discriminators_and_loads_as_maidac(constant_demos, tmp_path):
    learner, cfg = _quick(hidden=16, batch=32, episodes=2, eval_every=2, checkpoint_every=2)
    learner = MADACConfig(sac=learner.sac, disc=DiscriminatorConfig(hidden=16, centralised=False))
    train(learner, cfg, constant_demos, tmp_path / "run", reference=REFERENCE, progress=False)
    assert make_policy(f"maidac:{tmp_path / 'run'}").meta["algorithm"] == "maidac"
    with pytest.raises(ValueError, match="a maidac policy, not madac"):
        make_policy(f"madac:{tmp_path / 'run'}")
    _, meta = load_checkpoint(tmp_path / "run" / "checkpoint.safetensors", "training")
    assert meta["algorithm"] == "maidac"


def test_madac_with_centralised_critics_reads_the_team_and_survives_its_config(constant_demos, tmp_path):
    from fisher.learn.train import config_from_json, config_to_json
    learner, cfg = _quick(hidden=16, batch=32, episodes=2, eval_every=2, checkpoint_every=2)
    learner = MADACConfig(sac=learner.sac, disc=learner.disc, critics="centralised")
    train(learner, cfg, constant_demos, tmp_path / "run", reference=REFERENCE, progress=False)
    arrays, meta = load_checkpoint(tmp_path / "run" / "checkpoint.safetensors", "training")
    back, _ = config_from_json(meta["config"])
    assert back.critics == "centralised"
    obs_dim = meta["obs_dim"] + 1  # with the absorbing indicator
    first = [k for k in arrays if k.startswith("learner/sac.critic.") and k.endswith("weight")][0]
    assert arrays[first].shape[1] == 2 * (obs_dim + 2)  # both agents' (s, a)
    assert config_to_json(back, cfg)["learner"]["critics"] == "centralised"
    with pytest.raises(ValueError, match="critics"):
        MADACConfig(critics="shared")


def test_the_bc_term_pulls_the_actor_to_the_expert_within_madac_updates(constant_demos):
    from fisher.learn.buffers import ObservationScaler, ReplayBuffer
    from fisher.learn.madac import MADAC
    ds = load_dataset(constant_demos)
    obs = np.concatenate([r.extras["observations"] for r in ds.episodes])
    expert = ReplayBuffer(20_000, 2, 12, [0.0, -1.0], [2.4, 1.0], seed=0)
    expert.add_dataset(ds)
    # Policy data: the expert's states with uniformly random actions, so that D and the critics
    # have something to learn but no reason to prefer the expert's action.
    replay = ReplayBuffer(20_000, 2, 12, [0.0, -1.0], [2.4, 1.0], seed=1)
    replay.add_dataset(ds)
    rng = np.random.default_rng(0)
    replay.actions[:replay.size] = np.stack([rng.uniform(0, 2.4, replay.actions[:replay.size].shape[:-1]),
                                             rng.uniform(-1, 1, replay.actions[:replay.size].shape[:-1])], -1)
    errors = {}
    for w in (0.0, 4.0):
        torch.manual_seed(0)
        learner = MADAC(2, 12, [0.0, -1.0], [2.4, 1.0], ObservationScaler.fit(obs),
                        MADACConfig(sac=SACConfig(hidden=32, batch_size=64, lr=1e-3), bc_weight=w))
        for _ in range(300):
            out = learner.update(replay.sample(64), expert.sample(64))
        assert ("actor_penalty" in out) == (w > 0)
        errors[w] = np.median(np.abs(learner.act(obs[::7], deterministic=True) - EXPERT_ACTION))
    assert errors[4.0] < 0.3 * errors[0.0], errors
    with pytest.raises(ValueError, match="bc_weight"):
        MADACConfig(bc_weight=-1.0)
