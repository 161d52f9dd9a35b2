"""The environments: PettingZoo API, invariances, batch = singles, bad input."""
import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fisher import make_env
from fisher.experts.pursuit import PursuitPolicy
from fisher.sim.batch import BatchEnv
from fisher.sim.config import config_with_overrides
from fisher.sim.names import STATUS_NAMES
from fisher.sim.reward import reward_from_terms


@pytest.mark.parametrize("sim", ["sim1", "sim2"])
@pytest.mark.parametrize("n", [2, 3, 4])
def test_parallel_api(sim, n):
    env = make_env("4", n, sim=sim, seed=0)
    parallel_api_test(env, num_cycles=200)


def test_sim1_unicycle_option_passes_api():
    parallel_api_test(make_env("2", 2, sim="sim1", action_mode="unicycle", seed=1), num_cycles=100)


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_observation_size(n):
    env = make_env("3", n, seed=0)
    obs, _ = env.reset()
    assert all(o.shape == (4 * n + 4,) and o.dtype == np.float32 for o in obs.values())


def _random_world(batch, rng):
    n, m = batch.n_agents, batch.obst.shape[1]
    batch.auv[0, :, :2] = rng.uniform(-15, 15, (n, 2))
    batch.auv[0, :, 2] = rng.uniform(-np.pi, np.pi, n)
    batch.vel_xy[0] = rng.uniform(-2, 2, (n, 2))
    batch.tgt_pos[0] = rng.uniform(-5, 5, 2)
    batch.tgt_vel[0] = rng.uniform(-1.5, 1.5, 2)
    batch.obst[0, :, :2] = rng.uniform(-30, 30, (m, 2))
    batch.obst[0, :, 2] = 4.0


def _transform(batch, phi, shift):
    c, s = math.cos(phi), math.sin(phi)
    R = np.array([[c, -s], [s, c]])
    batch.auv[0, :, :2] = batch.auv[0, :, :2] @ R.T + shift
    batch.auv[0, :, 2] += phi
    batch.vel_xy[0] = batch.vel_xy[0] @ R.T
    batch.tgt_pos[0] = R @ batch.tgt_pos[0] + shift
    batch.tgt_vel[0] = R @ batch.tgt_vel[0]
    batch.obst[0, :, :2] = batch.obst[0, :, :2] @ R.T + shift


@pytest.mark.parametrize("n", [2, 3, 4])
def test_rotating_and_translating_the_world_leaves_observations_unchanged(n):
    rng = np.random.default_rng(n)
    b = BatchEnv("4", n, 1, config_with_overrides("sim1", {}))
    b.reset(seed=0)
    rows = np.ones(1, dtype=bool)
    seen = 0
    for _ in range(20):
        _random_world(b, rng)
        b._sense(rows)
        before, lam, terms = b.obs.copy(), b.lam.copy(), b.terms.copy()
        seen += np.count_nonzero(before[0, :, -4:])
        _transform(b, rng.uniform(-np.pi, np.pi), rng.uniform(-100, 100, 2))
        b._sense(rows)
        np.testing.assert_allclose(b.obs, before, atol=2e-4)
        np.testing.assert_allclose(b.lam, lam, rtol=1e-9)
        np.testing.assert_allclose(b.terms, terms, atol=1e-9)
    assert seen > 0  # some obstacles were detected, so that part of the observation is tested too


def test_observation_content_in_heading_frame():
    b = BatchEnv("1", 2, 1, config_with_overrides("sim1", {}))
    b.reset(seed=0)
    b.auv[0, 0, :3] = [0, 0, math.pi / 2]  # facing +y
    b.auv[0, 1, :3] = [10, 0, 0]
    b.vel_xy[0] = [[0, 1], [1, 0]]
    b.tgt_pos[0] = [0, 12]
    b.tgt_vel[0] = [1.2, 0]
    b._sense(np.ones(1, dtype=bool))
    o = b.obs[0, 0]
    np.testing.assert_allclose(o[:2], [12, 0], atol=1e-5)      # target straight ahead
    np.testing.assert_allclose(o[2:4], [-1, -1.2], atol=1e-5)  # (1.2, -1) world, seen from heading +y
    np.testing.assert_allclose(o[4:6], [0, -10], atol=1e-5)    # AUV 1 to the right
    np.testing.assert_allclose(o[8:], 0.0)                     # no obstacles in scenario 1


def _run_pursuit_batch(scenario, n, seeds, sim="sim2", steps=150, **kw):
    cfg = config_with_overrides(sim, kw)
    batch = BatchEnv(scenario, n, len(seeds), cfg)
    batch.reset(seed=list(seeds))
    pol = PursuitPolicy()
    pol.v_max_mps = cfg.v_max_mps
    out = []
    for _ in range(steps):
        acts = np.stack([pol.act(None, batch.world(b)) for b in range(len(seeds))])
        out.append(batch.step(acts))
    return out


def test_batch_equals_single_environments():
    seeds = [3, 11, 12, 40]
    batched = _run_pursuit_batch("4", 3, seeds, randomize=True)
    for k, seed in enumerate(seeds):
        single = _run_pursuit_batch("4", 3, [seed], randomize=True)
        for (ob, rb, tb, trb, ib), (os_, rs, ts, trs, is_) in zip(batched, single):
            np.testing.assert_array_equal(ob[k], os_[0])
            np.testing.assert_array_equal(rb[k], rs[0])
            assert tb[k] == ts[0] and trb[k] == trs[0]
            np.testing.assert_array_equal(ib["reward_terms"][k], is_["reward_terms"][0])


def test_pettingzoo_env_equals_batch_row():
    env = make_env("2", 2, sim="sim2", seed=5)
    obs, _ = env.reset()
    pol = PursuitPolicy()
    pol.reset(env)
    batch = BatchEnv("2", 2, 1, env.config)
    bobs, _ = batch.reset(seed=5)
    for _ in range(50):
        act = pol.act(None, env.world())
        obs, rew, *_ = env.step({a: act[i] for i, a in enumerate(env.possible_agents)})
        bobs, brew, *_ = batch.step(act[None])
        np.testing.assert_array_equal(np.stack(list(obs.values())), bobs[0])
        np.testing.assert_array_equal(list(rew.values()), brew[0])


def test_different_seeds_give_different_noise_and_same_seed_repeats():
    a = _run_pursuit_batch("1", 2, [1], steps=20)
    b = _run_pursuit_batch("1", 2, [1], steps=20)
    c = _run_pursuit_batch("1", 2, [2], steps=20)
    np.testing.assert_array_equal(a[-1][0], b[-1][0])
    assert not np.array_equal(a[-1][0], c[-1][0])


def test_sim1_has_no_noise_and_moves_exactly():
    env = make_env("1", 2, sim="sim1", seed=0)
    env.reset()
    w0 = env.world()
    env.step({"auv_0": np.array([1.0, 0.5]), "auv_1": np.array([0.0, -2.0])})
    w1 = env.world()
    np.testing.assert_allclose(w1.auv_state[:, :2] - w0.auv_state[:, :2], [[0.08, 0.04], [0.0, -0.16]], atol=1e-12)
    np.testing.assert_allclose(w1.auv_state[1, 2], -math.pi / 2)


def test_reward_terms_recombine_to_reward_for_every_setting():
    for setting in ("cooperative", "mixed", "split"):
        out = _run_pursuit_batch("3", 3, [0], sim="sim2", steps=30, reward_setting=setting)
        for _, rew, _, _, info in out:
            np.testing.assert_allclose(reward_from_terms(info["reward_terms"], setting, 3), rew, atol=1e-12)


def test_reward_values_for_known_geometry():
    cfg = config_with_overrides("sim1", {"reward_setting": "mixed"})
    b = BatchEnv("1", 2, 1, cfg)
    b.reset(seed=0)
    b.auv[0, 0, :2] = [0, 15]   # 15 m from target: excess 3
    b.auv[0, 1, :2] = [0, -20]  # excess 8; AUVs 35 m apart
    b.tgt_pos[0] = [0, 0]
    b._sense(np.ones(1, dtype=bool))
    lam = 2 * (73 - (20 * math.log10(35) + 35 * 1.1870e-3))
    r_l = 100 - lam
    t = b.terms[0]
    np.testing.assert_allclose(t[:, 0], [3, 3])
    np.testing.assert_allclose(t[:, 1], [3, 8])
    np.testing.assert_allclose(t[:, 2], [0, 0])
    np.testing.assert_allclose(t[:, 3], r_l, atol=1e-3)
    np.testing.assert_allclose(b.rew[0], -0.25 * (0.5 * 3 + 0.5 * np.array([3, 8])) - 0.1 * r_l, atol=1e-3)


def test_collision_terminates_and_marks_absorbing():
    env = make_env("2", 2, sim="sim1", seed=0)
    env.reset()
    # Drive AUV 0 straight at the obstacle at the origin.
    for _ in range(2000):
        p = env.world().auv_state[0, :2]
        d = -p / np.linalg.norm(p) * 2.4
        obs, rew, term, trunc, info = env.step({"auv_0": d, "auv_1": np.array([0.0, 0.0])})
        if not env.agents:
            break
    assert term["auv_0"] and not trunc["auv_0"]
    assert info["auv_0"]["absorbing"] and env.termination_reason in ("collision", "target_lost")
    assert STATUS_NAMES[info["auv_0"]["status"]] == env.termination_reason


def test_losing_the_target_terminates_after_two_seconds():
    env = make_env("1", 2, sim="sim1", seed=0)
    env.reset()
    steps = 0
    while env.agents:
        obs, rew, term, trunc, info = env.step({a: np.array([-2.4, 0.0]) for a in env.possible_agents})
        steps += 1
    assert env.termination_reason == "target_lost"
    # Start ~13-18 m behind the target, separating at 3.6 m/s: out of 25 m range in about 2-3 s, then 2 s more.
    assert 40 < steps < 110


def test_time_limit_truncates():
    env = make_env("1", 2, sim="sim1", seed=0)
    for what in ("max_steps", "episode_seed", "termination_reason"):  # no episode before the first reset
        with pytest.raises(RuntimeError, match=f"TrackingEnv.{what}: no episode yet"):
            getattr(env, what)
    env.reset()
    assert env.max_steps == 856 and env.termination_reason == ""  # scenario 1 at dt 0.08 s
    pol = PursuitPolicy()
    pol.reset(env)
    while env.agents:
        act = pol.act(None, env.world())
        obs, rew, term, trunc, info = env.step({a: act[i] for i, a in enumerate(env.possible_agents)})
    assert trunc["auv_0"] and not term["auv_0"]
    assert not info["auv_0"]["absorbing"]
    assert env.termination_reason == "time_limit"


def test_out_of_range_actions_are_clipped_and_counted():
    env = make_env("1", 2, sim="sim2", seed=0)
    env.reset()
    _, _, _, _, info = env.step({"auv_0": np.array([5.0, 3.0]), "auv_1": np.array([1.0, 0.0])})
    assert info["auv_0"]["action_clip_count"] == 1 and info["auv_1"]["action_clip_count"] == 0
    np.testing.assert_allclose(info["auv_0"]["applied_action"], [2.4, 1.0])
    np.testing.assert_allclose(info["auv_1"]["applied_action"], [1.0, 0.0])


def test_bad_input_errors_name_the_parameter():
    with pytest.raises(ValueError, match="n_agents"):
        make_env("1", 1)
    with pytest.raises(ValueError, match="scenario"):
        make_env("7", 2)
    with pytest.raises(ValueError, match="sim"):
        make_env("1", 2, sim="sim3")
    with pytest.raises(TypeError, match="unknown environment option"):
        make_env("1", 2, v_maxx=3)
    with pytest.raises(ValueError, match="reward setting"):
        make_env("1", 2, reward_setting="selfish")
    env = make_env("1", 2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match="finite"):
        env.step({"auv_0": np.array([np.nan, 0.0]), "auv_1": np.array([1.0, 0.0])})
    with pytest.raises(ValueError, match="one action per agent"):
        env.step({"auv_0": np.array([1.0, 0.0])})


def test_render_rgb_array():
    env = make_env("3", 2, sim="sim2", seed=0, render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # something was drawn
    assert make_env("3", 2).render() is None


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_sim2_kernel_dynamics_equal_the_casadi_step(integrator):
    """The compiled simulator moves each AUV exactly as the CasADi discrete model does."""
    from fisher.dynamics.current import CurrentParams
    from fisher.dynamics.discretize import casadi_step_function
    cur = CurrentParams(mean_speed_mps=0.2, direction_rad=0.7, sigma_mps=0.0)
    cfg = config_with_overrides("sim2", {"current": cur, "integrator": integrator})
    b = BatchEnv("1", 3, 2, cfg)
    b.reset(seed=0)
    F = casadi_step_function(cfg.dt_s, integrator)
    rng = np.random.default_rng(1)
    for _ in range(40):
        act = np.c_[rng.uniform(0, 2.4, 6), rng.uniform(-1, 1, 6)].reshape(2, 3, 2)
        x0 = b.auv.copy()
        b.step(act)
        for k in range(2):
            for i in range(3):
                ref = np.array(F(x0[k, i], act[k, i], b.cur[k])).ravel()
                ref[2] = (ref[2] + np.pi) % (2 * np.pi) - np.pi
                np.testing.assert_allclose(b.auv[k, i], ref, rtol=0, atol=1e-9)
