"""The RL sim2sim tracker: its Gymnasium task, SAC training on it, and the shipped tracker."""
from __future__ import annotations

import inspect
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from fisher.dynamics.discretize import step_auvs
from fisher.experts.tracker import WaypointTracker
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.pretrained import pretrained_path
from fisher.learn.rl_tracker import (CHECKPOINT_FILE, RLTracker, RLTrackerTrainConfig, evaluate_tracking,
                                     make_rl_tracker, pretrained_tracker, pretrained_tracker_path, train_rl_tracker)
from fisher.learn.sac import SACConfig
from fisher.sim.config import EnvConfig
from fisher.sim.waypoint_env import (OBS_DIM, WaypointBatch, WaypointConfig, WaypointEnv, reference_derivatives,
                                     reference_path, tracking_reward)

SHORT = WaypointConfig(episode_steps=60)


# ------------------------------------------------------------ the env
def test_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # advice about unbounded / unnormalised boxes, not errors
        check_env(WaypointEnv(SHORT), skip_render_check=True)


def test_reward_by_hand():
    # 3-4-5 triangle and a unit velocity error on x: -(5 + (1 + 0) / 2).
    r = tracking_reward([[3.0, 4.0]], [[1.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]])
    assert r == pytest.approx([-5.5])
    assert tracking_reward([[3.0, 4.0]], [[1.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]], 2.0, 0.0) == pytest.approx([-10.0])


def test_env_reward_is_distance_and_velocity_mse_of_the_next_state():
    """On a hand-built episode: waypoint on a straight line at 1 m/s, AUV 2 m beside it."""
    dt = EnvConfig().dt_s
    batch = WaypointBatch(1, SHORT)
    batch.reset_rows([0], [0])
    P = batch.refs.shape[1]
    batch.refs[0] = np.stack([np.arange(P) * dt * 1.0, np.zeros(P)], axis=1)
    batch.currents[0] = 0.0
    batch.auv_state[0] = [0.0, 2.0, 0.0, 1.0, 0.0, 0.0]
    batch.auv_vel_xy[0] = [1.0, 0.0]
    _, rew, trunc, info = batch.step([[1.0, 0.0]])
    x, y = batch.auv_state[0, :2]
    vx, vy = batch.auv_vel_xy[0]
    p_ref, v_ref = np.array([dt, 0.0]), np.array([1.0, 0.0])  # step 1; central difference of a straight line
    expected = -(math.hypot(x - p_ref[0], y - p_ref[1]) + ((vx - v_ref[0]) ** 2 + (vy - v_ref[1]) ** 2) / 2)
    assert rew[0] == pytest.approx(expected, abs=1e-12)
    assert info["distance_m"][0] == pytest.approx(math.hypot(x - dt, y))
    assert 1.9 < info["distance_m"][0] < 2.1 and not trunc[0]


def test_env_is_repeatable_under_a_seed():
    def episode(seed):
        env = WaypointEnv(SHORT)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(7)
        out, done = [obs], False
        while not done:
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
            done = term or trunc
        return np.concatenate(out)
    a, b, c = episode(3), episode(3), episode(4)
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_reference_paths_stay_in_the_action_box():
    ec = EnvConfig()
    for seed in range(5):
        p = reference_path(np.random.default_rng(seed), 2000, ec.dt_s, ec.v_max_mps, ec.w_max_radps)
        v = np.diff(p, axis=0) / ec.dt_s
        speed = np.hypot(*v.T)
        course = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
        moving = (speed[1:] > 1e-6) & (speed[:-1] > 1e-6)  # a point at rest has no course
        assert speed.max() <= ec.v_max_mps + 1e-9
        assert np.abs(np.diff(course) / ec.dt_s)[moving].max() <= ec.w_max_radps + 1e-9
        assert speed.max() > 1.0  # it does move
    # Derivatives are the central differences Sim2SimPolicy uses; p[-1] = p[0] before the start.
    v0, a0 = reference_derivatives(p, 0, ec.dt_s)
    assert np.allclose(v0, (p[1] - p[0]) / (2 * ec.dt_s)) and np.allclose(a0, (p[1] - p[0]) / ec.dt_s ** 2)


# ------------------------------------------------------------ training
def _tiny(steps, **kw):
    """A waypoint that starts beside the AUV at rest and flies straight on at 0.5 m/s, no current.
    The untrained actor's mean command (about v_max / 2, a random turn rate) leaves it
    behind; a learned one follows.  Faster settings than the paper's (lr 1e-3, initial
    alpha 0.05, gamma 0.9), so that a few hundred updates tell."""
    task = WaypointConfig(episode_steps=40, start_on_reference_p=1.0, stop_p=0.0, straight_p=1.0,
                          speed_range_mps=(0.5, 0.5), current_speed_range_mps=(0.0, 0.0))
    base = dict(steps=steps, n_envs=4, warmup_steps=200, updates_per_step=4, eval_every=10 ** 6,
                checkpoint_every=10 ** 6, eval_episodes=4, task=task,
                sac=SACConfig(hidden=32, layers=2, batch_size=64, lr=1e-3, initial_alpha=0.05, gamma=0.9))
    return RLTrackerTrainConfig(**dict(base, **kw))


def test_sac_learns_to_follow_a_waypoint(tmp_path):
    cfg = _tiny(1000)
    path = train_rl_tracker(tmp_path, cfg, progress=False)
    trained = RLTracker.load(path)
    torch.manual_seed(0)
    untrained = _untrained_tracker(cfg)
    seeds = range(50, 58)

    def flier(tracker):
        def act(obs):
            # The batch gives observations; route them through the tracker's actor and scaler.
            from fisher.learn.buffers import with_indicator
            x = tracker.scaler(torch.from_numpy(with_indicator(obs))[None])
            return tracker.actor(x)[2][0].detach().numpy().astype(float)
        return act
    rms_untrained = evaluate_tracking(flier(untrained), cfg.task, EnvConfig(), seeds)["rms_m"]
    rms_trained = evaluate_tracking(flier(trained), cfg.task, EnvConfig(), seeds)["rms_m"]
    print(f"\nfollow a waypoint: untrained RMS {rms_untrained:.3f} m, trained {rms_trained:.3f} m")
    assert rms_untrained > 0.4
    # Measured over training seeds 0-3: 0.19-0.27 of the untrained RMS; not learning stays near 1.
    assert rms_trained < 0.5 * rms_untrained


def _untrained_tracker(cfg):
    from fisher.learn.buffers import ObservationScaler
    from fisher.learn.sac import SAC
    batch = WaypointBatch(1, cfg.task)
    sac = SAC(1, OBS_DIM + 1, batch.action_low, batch.action_high, cfg.sac)
    return SimpleNamespace(actor=sac.actor, scaler=ObservationScaler(np.zeros(OBS_DIM), np.ones(OBS_DIM)))


def test_resume_reaches_the_uninterrupted_weights(tmp_path):
    cfg = _tiny(400, checkpoint_every=200)
    train_rl_tracker(tmp_path / "a", cfg, progress=False)
    train_rl_tracker(tmp_path / "b", _tiny(200, checkpoint_every=200), progress=False)
    train_rl_tracker(tmp_path / "b", cfg, resume=True, progress=False)
    a, _ = load_checkpoint(tmp_path / "a" / CHECKPOINT_FILE, "rl-tracker-training")
    b, _ = load_checkpoint(tmp_path / "b" / CHECKPOINT_FILE, "rl-tracker-training")
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k]) for k in a if k.startswith("sac/"))
    with pytest.raises(ValueError, match="another configuration"):
        train_rl_tracker(tmp_path / "b", _tiny(400, checkpoint_every=100), resume=True, progress=False)


# ------------------------------------------------------------ the shipped tracker
def test_rl_tracker_has_the_waypoint_tracker_interface():
    for method in ("reset", "act"):
        want = list(inspect.signature(getattr(WaypointTracker, method)).parameters)
        assert list(inspect.signature(getattr(RLTracker, method)).parameters) == want
    assert callable(RLTracker.for_env)
    assert pretrained_tracker_path().is_file()


def test_shipped_tracker_follows_a_straight_line_in_a_current():
    """1.2 m/s along a line at 30 degrees, 0.15 m/s cross current, from rest at the start facing +x."""
    tracker, ec = pretrained_tracker(), EnvConfig()
    dt, T = ec.dt_s, 400
    course = math.radians(30.0)
    t = np.arange(T + 8) * dt
    refs = np.stack([1.2 * t * math.cos(course), 1.2 * t * math.sin(course)], axis=1)
    refs[:3] = refs[0]  # at rest for the first steps, then moving (a speed step, as APF starts)
    current = np.array([-0.15 * math.sin(course), 0.15 * math.cos(course)])
    s = np.zeros((1, 6))
    vel = np.zeros((1, 2))
    tracker.reset(1, s[:, 2])
    err = []
    for k in range(T):
        v, a = reference_derivatives(refs, k, dt)
        vl, al = reference_derivatives(refs, k + tracker.preview_steps, dt)
        err.append(math.hypot(*(s[0, :2] - refs[k])))
        cmd = tracker.act(s, vel, refs[k][None], v[None], a[None], vl[None], al[None])
        assert cmd.shape == (1, 2) and 0 <= cmd[0, 0] <= ec.v_max_mps and abs(cmd[0, 1]) <= ec.w_max_radps
        s = step_auvs(s, cmd, current, dt, ec.integrator, ec.vehicle, ec.lowlevel)
        c, sn = math.cos(s[0, 2]), math.sin(s[0, 2])
        vel = np.array([[c * s[0, 3] - sn * s[0, 4], sn * s[0, 3] + c * s[0, 4]]]) + current
    err = np.array(err)
    rms = float(np.sqrt(np.mean(err[int(5 / dt):] ** 2)))
    print(f"\nshipped RL tracker, straight line: RMS after 5 s {rms:.3f} m, peak {err.max():.3f} m")
    assert rms < 0.2 and err.max() < 2.0


def test_one_actor_serves_any_number_of_auvs():
    tracker = pretrained_tracker()
    s = np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0], [5.0, 1.0, 1.0, 0.5, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    vel = s[:, 3:5].copy()
    p, v = s[:, :2] + [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    out = tracker.act(s, vel, p, v)  # no a_ref, no lead: backward difference and the current derivatives
    assert out.shape == (3, 2) and np.allclose(out[0], out[2])
    assert np.allclose(tracker.act(s[:1], vel[:1], p[:1], v[:1]), out[:1], atol=1e-6)


def test_bad_files_and_setups_give_clear_errors(tmp_path):
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\x00not a safetensors file" * 10)
    with pytest.raises(ValueError, match="not a readable safetensors"):
        RLTracker.load(bad)
    with pytest.raises(FileNotFoundError):
        RLTracker.load(tmp_path / "missing.safetensors")
    with pytest.raises(ValueError, match="not an RL tracker"):
        RLTracker.load(pretrained_path("madac", "1", 2))
    with pytest.raises(ValueError, match="'rl' or 'rl:PATH'"):
        make_rl_tracker("lqr")
    other = SimpleNamespace(config=EnvConfig(dt_s=0.05))
    with pytest.raises(ValueError, match="dt_s trained 0.08"):
        RLTracker.for_env(other)
    assert isinstance(make_rl_tracker("rl", SimpleNamespace(config=EnvConfig())), RLTracker)
