"""Decision Transformer: causality, masked loss, imitation in sim2, returns-to-go at execution, files."""
import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.data.dataset import record_dataset
from fisher.data.rollout import rollout
from fisher.learn.buffers import ObservationScaler, dataset_scaler, TrajectoryWindows
from fisher.learn.checkpoint import load_checkpoint, save_checkpoint
from fisher.learn.dt import DecisionTransformer, DTConfig, DTPolicy, load_dt, save_dt

torch.set_num_threads(1)
LOW, HIGH = [0.0, -1.0], [2.4, 1.0]
SMALL = DTConfig(context=6, layers=2, embed=32, dropout=0.0, lr=1e-3, max_timestep=500)


class ConstantExpert:
    name = "constant"

    def reset(self, env):
        self.n = env.n_agents

    def act(self, obs, world):
        return np.tile([2.0, -0.5], (self.n, 1))


@pytest.fixture(scope="module")
def demos():
    return record_dataset(make_env("1", 2, sim="sim2"), ConstantExpert(), [0], scenario="1", expert="synthetic",
                          randomize=False, progress=False)


def _model(config=SMALL, obs_dim=3):
    torch.manual_seed(0)
    return DecisionTransformer(2, obs_dim, LOW, HIGH, ObservationScaler(np.zeros(obs_dim), np.ones(obs_dim)),
                               config).eval()


def test_dt_is_causal_over_returns_states_and_actions():
    model = _model()
    g = torch.Generator().manual_seed(0)
    R, s, a = torch.randn(2, 6, generator=g), torch.randn(2, 6, 3, generator=g), torch.rand(2, 6, 2, generator=g)
    ts, agent = torch.arange(6).expand(2, 6), torch.tensor([0, 1])
    out = model(R, s, a, ts, agent)
    for change in ("R", "s", "a"):
        R2, s2, a2 = R.clone(), s.clone(), a.clone()
        {"R": R2, "s": s2, "a": a2}[change][:, 3] += 300.0 if change == "R" else 2.0  # R is read / 100
        out2 = model(R2, s2, a2, ts, agent)
        first_moved = 4 if change == "a" else 3  # a_3 is read from step 4 on
        assert torch.allclose(out[:, :first_moved], out2[:, :first_moved], atol=1e-6), change
        assert not torch.allclose(out[:, first_moved], out2[:, first_moved], atol=1e-4), change


def test_loss_ignores_padding():
    model = _model()
    g = torch.Generator().manual_seed(1)
    batch = {"returns_to_go": torch.randn(3, 6, generator=g), "states": torch.randn(3, 6, 3, generator=g),
             "actions": torch.rand(3, 6, 2, generator=g), "timesteps": torch.arange(6).expand(3, 6),
             "agent": torch.tensor([0, 1, 0]), "mask": torch.tensor([[True] * 6, [True] * 2 + [False] * 4,
                                                                      [True] * 4 + [False] * 2])}
    batch["history_actions"] = torch.rand(3, 6, 2, generator=g)
    base = model.evaluate_loss(batch)
    for k in ("returns_to_go", "states", "actions", "history_actions"):
        b2 = dict(batch)
        b2[k] = batch[k].clone()
        b2[k][1, 2:] = 50.0  # padding of window 1
        assert model.evaluate_loss(b2) == pytest.approx(base, abs=1e-6), k


def test_dt_imitates_and_tracks_returns_in_sim2(demos, tmp_path):
    torch.manual_seed(0)
    cfg = DTConfig(context=8, layers=2, embed=64, dropout=0.0, lr=1e-3, max_timestep=500)
    model = DecisionTransformer(2, 12, LOW, HIGH, dataset_scaler(demos), cfg)
    wins = TrajectoryWindows(demos, context=cfg.context, seed=0)
    probe = wins.sample(128)
    before = model.evaluate_loss(probe)
    for _ in range(150):
        model.update(wins.sample(cfg.batch_size))
    after = model.evaluate_loss(probe)
    assert after < 0.05 * before, (before, after)

    env = make_env("1", 2, sim="sim2")
    target = float(demos.episodes[0].extras["rewards_all_settings"][:, 0].sum(axis=0).mean())
    policy = DTPolicy(model, target)
    rec = rollout(env, policy, seed=3)
    assert rec.n_steps > 20
    assert np.abs(rec.actions - [2.0, -0.5]).mean() < 0.05
    # R drops by the env's own reward of every step but the last (the one after the final act).
    assert np.allclose(policy._R, target - rec.rewards[:-1].sum(axis=0), atol=1e-3)

    path = save_dt(tmp_path / "dt.safetensors", model)
    rec2 = rollout(env, DTPolicy(load_dt(path), target), seed=3)
    assert np.array_equal(rec2.actions, rec.actions)


def test_load_dt_rejects_mismatched_files(tmp_path):
    path = save_dt(tmp_path / "dt.safetensors", _model())
    assert load_dt(path).config == SMALL
    arrays, meta = load_checkpoint(path, "dt")
    meta = {k: v for k, v in meta.items() if k not in ("format", "format_version")}
    save_checkpoint(tmp_path / "b1.safetensors", arrays, dict(meta, config=dict(meta["config"], embed=64)))
    with pytest.raises(ValueError, match="shape"):
        load_dt(tmp_path / "b1.safetensors")
    save_checkpoint(tmp_path / "b2.safetensors", arrays, dict(meta, config=dict(meta["config"], extra=1)))
    with pytest.raises(ValueError, match="config fields"):
        load_dt(tmp_path / "b2.safetensors")
    save_checkpoint(tmp_path / "b3.safetensors", arrays, dict(meta, kind="maigdt"))
    with pytest.raises(ValueError, match="expected 'dt'"):
        load_dt(tmp_path / "b3.safetensors")
    with pytest.raises(ValueError, match="return_scale"):
        DTConfig(return_scale=0.0)
