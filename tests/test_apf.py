"""The APF expert in sim1: the paper's expert figures, safety, the gap, limits, config.

Every full episode is run once (module cache) and shared by the tests that
read it: scenarios 1-4 at N = 2, 3, 4, seed 0, about 20 000 steps in all.
"""
import math

import numpy as np
import pytest

from fisher import make_env
from fisher.eval.metrics import metrics
from fisher.data.rollout import rollout
from fisher.experts.apf import APFConfig, APFPolicy
from fisher.experts.formation import fit_shape, formation_slots
from fisher.sim.connectivity import algebraic_connectivity
from fisher.sim.sonar import pairwise_snr_db

SCENARIOS = ("1", "2", "3", "4")
SIZES = (2, 3, 4)
EXPERT_CONSISTENCY = {2: 100.1, 3: 150.2, 4: 200.2}  # Table II, the paper's expert


class Recorder:
    """Wraps a policy and keeps its raw outputs: the env clips what it applies,
    so the recorded actions alone could hide a limit violation."""

    def __init__(self, policy):
        self.policy, self.name, self.outputs = policy, policy.name, []

    def reset(self, env):
        self.outputs = []
        self.policy.reset(env)

    def act(self, obs, world):
        a = np.array(self.policy.act(obs, world), dtype=float)
        self.outputs.append(a)
        return a

    def episode_extras(self):
        return self.policy.episode_extras()


_CACHE = {}


def episode(scenario, n, config=APFConfig()):
    """(record, metrics, raw outputs (T, N, 2), initial headings (N,)) of one sim1 episode, cached."""
    key = (scenario, n, config)
    if key not in _CACHE:
        env = make_env(scenario, n, sim="sim1")
        rec_policy = Recorder(APFPolicy(config))
        record = rollout(env, rec_policy, seed=0)
        outputs = np.array(rec_policy.outputs)
        _CACHE[key] = (record, metrics(record), outputs, record.auv_state[0, :, 2].copy())
    return _CACHE[key]


def pair_distances(record):
    p = record.auv_state[:, :, :2]
    d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
    n = p.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=(1, 2))


# ------------------------------------------------------------------ shapes


@pytest.mark.parametrize("n", SIZES)
def test_formation_holds_d_min_and_the_paper_consistency(n):
    b, lat, b_col = formation_slots(n)
    target = n * pairwise_snr_db(14.02)
    nominal = np.stack([-b, lat], axis=1)
    column = np.stack([-b_col, np.zeros(n)], axis=1)
    for shape in (nominal, column):
        assert np.hypot(shape[:, 0], shape[:, 1]).min() == pytest.approx(12.0, abs=1e-6)
        assert algebraic_connectivity(shape) == pytest.approx(target, abs=1e-3)
        assert np.all(shape[:, 0] < 0)  # all behind the target
    assert algebraic_connectivity(nominal) == pytest.approx(EXPERT_CONSISTENCY[n], abs=0.1)
    # Each slot has its own place in the column, and the column starts d_min behind.
    assert sorted(b_col)[0] == pytest.approx(12.0) and len(set(np.round(b_col, 6))) == n


def test_formation_shapes_are_the_expected_polygons():
    b, lat, b_col = formation_slots(2)
    assert abs(lat[0] - lat[1]) == pytest.approx(14.02, abs=1e-6) and b[0] == pytest.approx(b[1])
    assert sorted(b_col)[1] - sorted(b_col)[0] == pytest.approx(14.02, abs=1e-6)
    b, lat, _ = formation_slots(4)
    pts = np.stack([b, lat], axis=1)
    d = np.sort(np.linalg.norm(pts[:, None] - pts[None], axis=-1)[np.triu_indices(4, 1)])
    side = d[:4].mean()
    assert side == pytest.approx(11.8, abs=0.05)  # a square: four sides, two diagonals
    assert np.allclose(d[:4], side) and np.allclose(d[4:], side * math.sqrt(2))


def test_fit_shape_scales_then_slides():
    lam = 3 * pairwise_snr_db(14.02)
    b, lat = fit_shape([0.0, 1.0, 2.0], [0.0, 0.0, 0.0], 12.0, lam)
    assert np.hypot(b, lat).min() == pytest.approx(12.0) and algebraic_connectivity(np.stack([b, lat], 1)) == \
        pytest.approx(lam)
    with pytest.raises(ValueError, match="same place"):
        fit_shape([1.0, 1.0], [0.0, 0.0], 12.0, lam)


# ---------------------------------------------------------------- episodes


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("n", SIZES)
def test_no_collision_no_danger(scenario, n):
    record, m, _, _ = episode(scenario, n)
    assert record.termination_reason == "time_limit"
    assert record.truncated and not record.terminated
    assert m["danger_time_s"] == 0.0
    if scenario != "1":
        assert m["min_obstacle_distance"] > 8.0
    # Not just outside the collision distance: the AUVs keep a working separation.
    assert pair_distances(record).min() > 5.0


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("n", SIZES)
def test_expert_figures(scenario, n):
    _, m, _, _ = episode(scenario, n)
    assert abs(m["min_distance_mean"] - 12.0) <= 1.0
    assert m["consistency_mean"] == pytest.approx(EXPERT_CONSISTENCY[n], rel=0.03)


def _gap_crossings(record, i):
    """y (m) wherever AUV i crosses x = 0 between the obstacles at (0, +-18)."""
    x, y = record.auv_state[:, i, 0], record.auv_state[:, i, 1]
    k = np.flatnonzero((np.sign(x[:-1]) != np.sign(x[1:])) & (np.abs(y[:-1]) < 10.0))
    return y[k]


@pytest.mark.parametrize("scenario", ["3", "4"])
@pytest.mark.parametrize("n", SIZES)
def test_all_auvs_pass_the_gap_in_single_file(scenario, n):
    record, m, _, _ = episode(scenario, n)
    for i in range(n):
        y = _gap_crossings(record, i)
        assert len(y) >= 1, f"AUV {i} never went between the obstacles"
        assert np.all(np.abs(y) < 1.0)  # on the target's trail, the only line with > 8 m on both sides
        assert record.auv_state[:, i, 0].max() > 10.0  # came round the east side first
    assert m["danger_time_s"] == 0.0
    # In the gap the formation is a column: nobody side by side, nobody crowded.
    assert pair_distances(record).min() > 5.0


def test_without_the_squeeze_the_formation_crowds_into_the_gap():
    # The control for the test above: the same expert with the squeeze off (no slot
    # clearance) still gets through, funnelled by the repulsion, but side by side.
    record, _, _, _ = episode("3", 4, APFConfig(slot_clearance_m=0.0))
    assert pair_distances(record).min() < 5.0


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("n", (2, 4))
def test_outputs_are_dynamically_feasible(scenario, n):
    record, _, out, psi0 = episode(scenario, n)
    cfg, dt = APFConfig(), record.dt_s
    lim = make_env(scenario, n, sim="sim1").config.limits
    assert out.shape == (record.n_steps, n, 2) and np.all(np.isfinite(out))
    speed = np.hypot(out[..., 0], out[..., 1])
    assert speed.max() <= lim.v_max_mps
    assert np.all(record.extras["action_clip_count"] == 0)
    assert np.abs(np.diff(speed, axis=0)).max() <= cfg.accel_max_mps2 * dt + 1e-9
    assert speed[0].max() <= cfg.accel_max_mps2 * dt + 1e-9  # the AUVs start at rest
    # Heading of the velocity: at most w_max dt per step since the last step it was defined.
    for i in range(n):
        last_psi, last_k = psi0[i], -1
        for k in np.flatnonzero(speed[:, i] > 1e-9):
            psi = math.atan2(out[k, i, 1], out[k, i, 0])
            turn = abs((psi - last_psi + math.pi) % (2 * math.pi) - math.pi)
            assert turn <= lim.w_max_radps * dt * (k - last_k) + 1e-9, (i, k)
            last_psi, last_k = psi, k


def test_unicycle_mode_gives_commands_inside_the_box():
    env = make_env("2", 2, sim="sim1", action_mode="unicycle")
    rec_policy = Recorder(APFPolicy())
    record = rollout(env, rec_policy, seed=0)
    out = np.array(rec_policy.outputs)
    c = env.config
    assert record.termination_reason == "time_limit"
    assert np.all((out[..., 0] >= 0) & (out[..., 0] <= c.v_max_mps))
    assert np.all(np.abs(out[..., 1]) <= c.w_max_radps + 1e-12)
    assert np.all(record.extras["action_clip_count"] == 0)
    assert metrics(record)["danger_time_s"] == 0.0


@pytest.mark.parametrize("action_mode", ["velocity", "unicycle"])
@pytest.mark.parametrize("v_max, w_max", [(1.6, 0.4), (3.0, 1.5)])
def test_the_limits_are_the_envs(action_mode, v_max, w_max):
    # A slower, less agile vehicle than Table I's, and a faster one: the expert keeps to the
    # env's box (it has no limits of its own), and the env never has to clip.
    env = make_env("3", 2, sim="sim1", action_mode=action_mode, v_max_mps=v_max, w_max_radps=w_max)
    rec_policy = Recorder(APFPolicy())
    record = rollout(env, rec_policy, seed=0)
    out = np.array(rec_policy.outputs)
    pol = rec_policy.policy
    assert (pol.v_max, pol.w_max, pol.dt_s) == (v_max, w_max, env.config.dt_s)
    speed = np.hypot(out[..., 0], out[..., 1]) if action_mode == "velocity" else out[..., 0]
    assert speed.max() <= v_max
    if action_mode == "unicycle":
        assert np.abs(out[..., 1]).max() <= w_max + 1e-12
    if v_max < 2.4:  # the tighter box is reached, so it is the one enforced
        assert speed.max() > 0.9 * v_max
        assert action_mode == "velocity" or np.abs(out[..., 1]).max() > 0.9 * w_max
    assert np.all(record.extras["action_clip_count"] == 0)
    assert record.termination_reason == "time_limit"


def test_squeeze_is_recorded_and_used_only_near_obstacles():
    record, _, _, _ = episode("1", 2)
    sq = record.extras["apf_squeeze"]
    assert sq.shape == (record.n_steps,) and np.all(sq == 1.0)  # open water: the full formation
    sq = episode("4", 2)[0].extras["apf_squeeze"]
    assert sq.min() == 0.0 and np.all((sq >= 0) & (sq <= 1))


# ------------------------------------------------------------------ config


@pytest.mark.parametrize("field, value", [
    ("d_min_m", 0.0), ("pair_spacing_m", -14.0), ("gain_per_s", float("nan")),
    ("obstacle_influence_m", float("inf")), ("accel_max_mps2", -0.5), ("turn_speed_mps", "fast"),
    ("morph_speed_mps", 0.0),
    ("slot_clearance_m", -1.0), ("lookahead_margin_s", -2.0), ("auv_separation_m", -5.0),
    ("squeeze_levels", 1), ("squeeze_levels", 2.5), ("squeeze_period_s", 0.0), ("heading_window_m", 0.0),
    ("obstacle_keep_m", 11.0), ("correction_max_mps", True),
])
def test_bad_config_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        APFConfig(**{field: value})


def test_the_config_has_no_limits_of_its_own():
    # The action box is the env's alone (env.config.limits), so it cannot disagree with it.
    with pytest.raises(TypeError):
        APFConfig(v_max_mps=2.0)


def test_policy_needs_a_config_and_a_reset():
    with pytest.raises(TypeError):
        APFPolicy({"d_min_m": 12.0})
    env = make_env("1", 2, sim="sim1")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        APFPolicy().act(None, env.world())
