"""Replay buffer with absorbing states, the normalised reward, checkpoints and policy files."""
import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.data.dataset import record_dataset
from fisher.experts.pursuit import PursuitPolicy
from fisher.learn.buffers import ObservationScaler, ReplayBuffer, absorbing_state
from fisher.learn.checkpoint import load_checkpoint, save_checkpoint
from fisher.learn.evaluate import NormalisedReward, batch_returns, failure_reward, random_returns
from fisher.learn.networks import SquashedGaussianActor
from fisher.learn.policy import load_policy, save_policy
from fisher.sim.config import config_with_overrides

LOW, HIGH = [0.0, -1.0], [2.4, 1.0]


def _step(e, n=2, d=3, value=0.0):
    obs = np.full((e, n, d), value, np.float32)
    return obs, np.full((e, n, 2), 0.5, np.float32), obs + 1.0, np.full((e, n), -1.0, np.float32)


def test_absorbing_transitions_only_at_termination():
    buf = ReplayBuffer(100, 2, 3, LOW, HIGH)
    obs, act, nxt, rew = _step(3)
    added = buf.add(obs, act, nxt, rew, terminated=np.array([False, True, False]))
    assert added == 4 and buf.size == 4
    s_a = absorbing_state(3)
    # Rows 0 and 2: real transitions, indicator 0 on both ends.
    for r in (0, 2):
        np.testing.assert_array_equal(buf.next_obs[r], np.tile([1, 1, 1, 0], (2, 1)))
        assert (buf.obs[r, :, -1] == 0).all()
    # Row 1 terminated: its next state is s_a, and the self-loop (s_a, a, s_a) follows at the end.
    np.testing.assert_array_equal(buf.next_obs[1], np.tile(s_a, (2, 1)))
    np.testing.assert_array_equal(buf.obs[3], np.tile(s_a, (2, 1)))
    np.testing.assert_array_equal(buf.next_obs[3], np.tile(s_a, (2, 1)))
    assert buf.env_reward[3].tolist() == [0.0, 0.0]
    assert (buf.actions[3, :, 0] >= 0).all() and (buf.actions[3, :, 0] <= 2.4).all()
    # A truncated step (terminated False) adds nothing absorbing.
    buf.add(*_step(2), terminated=np.array([False, False]))
    assert buf.size == 6 and (buf.obs[:6, 0, -1] == [0, 0, 0, 1, 0, 0]).all()


def test_ring_buffer_wraps_and_samples_agent_major():
    buf = ReplayBuffer(5, 2, 3, LOW, HIGH, seed=1)
    for k in range(4):
        buf.add(*_step(2, value=float(k)), terminated=np.array([False, False]))
    assert buf.size == 5 and buf.cursor == 3
    # 8 rows into 5: the 5 newest survive (one of k = 1, both of k = 2 and k = 3).
    assert sorted(buf.obs[:, 0, 0].tolist()) == [1.0, 2.0, 2.0, 3.0, 3.0]
    s = buf.sample(7)
    assert s["obs"].shape == (2, 7, 4) and s["actions"].shape == (2, 7, 2) and s["env_reward"].shape == (2, 7)


@pytest.fixture(scope="module")
def demos():
    env = make_env("1", 2, sim="sim2")
    return record_dataset(env, PursuitPolicy(), [0], scenario="1", expert="pursuit", randomize=False,
                          progress=False)


def test_dataset_fills_the_buffer_like_the_env(demos):
    rec = demos.episodes[0]
    buf = ReplayBuffer(10_000, 2, 12, LOW, HIGH)
    buf.add_dataset(demos)
    assert buf.size == rec.n_steps  # a time-limit end: no absorbing state
    np.testing.assert_array_equal(buf.obs[:rec.n_steps, :, :-1], rec.extras["observations"][:-1])
    np.testing.assert_array_equal(buf.actions[:rec.n_steps], rec.actions.astype(np.float32))
    with pytest.raises(ValueError, match="observations of shape"):
        ReplayBuffer(100, 3, 16, LOW, HIGH).add_dataset(demos)


def test_scaler_standardises_and_leaves_absorbing_states():
    rng = np.random.default_rng(0)
    obs = rng.normal(5.0, 3.0, (400, 2, 4)).astype(np.float32)
    obs[..., 3] = 0.0  # a constant feature keeps std 1
    sc = ObservationScaler.fit(obs)
    x = torch.from_numpy(np.concatenate([obs, np.zeros((400, 2, 1), np.float32)], -1))
    y = sc(x)
    np.testing.assert_allclose(y[..., :3].reshape(-1, 3).mean(0).numpy(), 0, atol=1e-4)
    np.testing.assert_allclose(y[..., :3].reshape(-1, 3).std(0).numpy(), 1, atol=1e-2)
    s_a = torch.from_numpy(absorbing_state(4))
    torch.testing.assert_close(sc(s_a), s_a)


def test_an_early_collision_scores_below_random_actions():
    cfg = config_with_overrides("sim2", {})
    seeds = [0, 1]

    def crash(obs):  # both AUVs steer at each other at full speed: they collide within seconds
        rel = obs[:, :, 4:6]  # the other AUV's position in the own heading frame
        w = np.clip(3.0 * np.arctan2(rel[..., 1], rel[..., 0]), -1.0, 1.0)
        return np.stack([np.full_like(w, 2.4), w], -1)

    crashed = batch_returns(crash, "1", 2, cfg, seeds)
    rand = random_returns("1", 2, cfg, seeds)
    assert np.all(crashed < rand.mean())
    ref = NormalisedReward(random=float(rand.mean()), expert=-50.0)
    assert ref(crashed) < 0.0 < ref([-60.0]) < 1.0 == pytest.approx(ref([-50.0]))
    assert failure_reward(2) < -13.0


def test_checkpoints_are_checked(tmp_path):
    p = save_checkpoint(tmp_path / "c.safetensors", {"w": np.arange(6.0).reshape(2, 3)}, {"kind": "test", "n": 2})
    arrays, meta = load_checkpoint(p, "test", expect={"n": 2})
    np.testing.assert_array_equal(arrays["w"], np.arange(6.0).reshape(2, 3))
    with pytest.raises(ValueError, match="n = 2, expected 3"):
        load_checkpoint(p, "test", expect={"n": 3})
    with pytest.raises(ValueError, match="'test' checkpoint, expected 'policy'"):
        load_checkpoint(p, "policy")
    (tmp_path / "trunc.safetensors").write_bytes(p.read_bytes()[:40])
    with pytest.raises(ValueError, match="corrupted or truncated"):
        load_checkpoint(tmp_path / "trunc.safetensors", "test")
    (tmp_path / "junk.safetensors").write_bytes(np.random.default_rng(0).bytes(500))
    with pytest.raises(ValueError, match="trunc|corrupted"):
        load_checkpoint(tmp_path / "junk.safetensors", "test")
    with pytest.raises(ValueError, match="folder"):
        load_checkpoint(tmp_path, "test")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.safetensors", "test")


def test_policy_file_round_trip_and_mismatch(tmp_path):
    torch.manual_seed(0)
    actor = SquashedGaussianActor(2, 13, 2, LOW, [2.4, 1.0], hidden=16)
    scaler = ObservationScaler(np.zeros(12), np.ones(12))
    save_policy(tmp_path / "p.safetensors", actor, scaler,
                {"algorithm": "madac", "n_agents": 2, "obs_dim": 12, "hidden": 16, "layers": 3})
    pol = load_policy(tmp_path / "p.safetensors")
    env = make_env("1", 2, sim="sim2", seed=0)
    obs, _ = env.reset()
    pol.reset(env)
    o = np.stack([obs[a] for a in env.possible_agents])
    expected = actor(scaler(torch.from_numpy(np.concatenate([o, np.zeros((2, 1), np.float32)], 1))[:, None]))[2]
    np.testing.assert_allclose(pol.act(o, None), expected[:, 0].detach().numpy(), atol=1e-6)
    with pytest.raises(ValueError, match="N = 2"):
        pol.reset(make_env("1", 3, sim="sim2"))
    with pytest.raises(ValueError, match="box"):
        pol.reset(make_env("1", 2, sim="sim2", w_max_radps=0.5))
