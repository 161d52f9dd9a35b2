"""The CBF safety filter: its QP by hand and against a general solver, its barrier's geometry, and
that it keeps a policy blind to obstacles out of scenario 4's danger zone."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from fisher.data.rollout import rollout
from fisher.eval.metrics import metrics
from fisher.experts.safety import (SafetyFilter, SafetyFilterConfig, barrier_rows, nearest_safe_action,
                                   separation_rows)
from fisher.policies import make_policy
from fisher.sim.env import make_env

LOW, HIGH = np.array([0.0, -1.0]), np.array([2.4, 1.0])


def test_the_qp_by_hand():
    u_ref = np.array([2.0, 0.5])
    # Feasible already: unchanged.
    assert np.array_equal(nearest_safe_action(u_ref, [[1.0, 0.0]], [1.0], LOW, HIGH), u_ref)
    # v <= 1.2 (as -v >= -1.2): only v moves.
    np.testing.assert_allclose(nearest_safe_action(u_ref, [[-1.0, 0.0]], [-1.2], LOW, HIGH), [1.2, 0.5])
    # v + w >= 3 in the scaled metric (scales 2.4 and 2): u = u_ref + t (2.4^2, 2^2), t = 0.5 / 9.76.
    t = 0.5 / (2.4 ** 2 + 2.0 ** 2)
    np.testing.assert_allclose(nearest_safe_action(u_ref, [[1.0, 1.0]], [3.0], LOW, HIGH),
                               [2.0 + t * 2.4 ** 2, 0.5 + t * 4.0])
    # Outside the box: clipped.
    np.testing.assert_allclose(nearest_safe_action([3.0, -2.0], np.zeros((0, 2)), np.zeros(0), LOW, HIGH),
                               [2.4, -1.0])
    # No common point (v >= 3 cannot hold in the box): the box point nearest to holding it, v = 2.4.
    assert nearest_safe_action(u_ref, [[1.0, 0.0]], [3.0], LOW, HIGH)[0] == pytest.approx(2.4)
    # A row with b = -inf binds nothing.
    assert np.array_equal(nearest_safe_action(u_ref, [[1.0, 0.0]], [-np.inf], LOW, HIGH), u_ref)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=2, max_size=2), st.integers(1, 3), st.integers(0, 10 ** 6))
def test_the_qp_is_as_good_as_a_general_solver(u_ref, m, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, 2))
    inside = rng.uniform(LOW, HIGH)  # a point of the box that every row admits: the QP is feasible
    b = A @ inside - rng.uniform(0.0, 1.0, size=m)
    u = nearest_safe_action(u_ref, A, b, LOW, HIGH)
    scale = HIGH - LOW

    def cost(x):
        return float((((x - u_ref) / scale) ** 2).sum())
    assert np.all(A @ u >= b - 1e-7) and np.all((u >= LOW) & (u <= HIGH))
    ref = minimize(cost, inside, method="SLSQP", bounds=list(zip(LOW, HIGH)),
                   constraints=[{"type": "ineq", "fun": lambda x: A @ x - b}], options={"ftol": 1e-12})
    assert cost(u) <= cost(ref.x) + 1e-7


def test_the_barrier_is_zero_at_the_keep_distance_and_its_rows_are_its_rate_of_change():
    cfg = SafetyFilterConfig(keep_m=8.5, lookahead_m=0.5, rate_per_s=0.3)
    obstacle = np.array([[0.0, 0.0, 8.0]])
    # An AUV heading +x whose look-ahead point is 8 + 8.5 + 0.5 m from the centre, on the -x side.
    state = np.array([[-17.0 - 0.5, 0.0, 0.0, 0, 0, 0]])
    A, b, h = barrier_rows(state, obstacle, [0.0, 0.0], cfg)
    assert h[0, 0] == pytest.approx(0.0)
    # Heading straight at the obstacle: dh/dt = -v, and a turn w moves the point sideways only.
    np.testing.assert_allclose(A[0, 0], [-1.0, 0.0], atol=1e-12)
    assert b[0, 0] == pytest.approx(0.0)  # at h = 0: the AUV may not approach at all
    # A current towards the obstacle must be outrun: b = -n . c.
    _, b_current, _ = barrier_rows(state, obstacle, [0.2, 0.0], cfg)
    assert b_current[0, 0] == pytest.approx(0.2)
    # dh/dt by finite difference along u = (v, w) matches A u.
    u, dt = np.array([1.3, 0.4]), 1e-6
    psi = state[0, 2] + u[1] * dt
    moved = state.copy()
    moved[0, :3] = [state[0, 0] + u[0] * dt, 0.0, psi]
    _, _, h1 = barrier_rows(moved, obstacle, [0.0, 0.0], cfg)
    assert (h1[0, 0] - h[0, 0]) / dt == pytest.approx(A[0, 0] @ u, abs=1e-5)
    # Far obstacles bind nothing.
    A_far, b_far, _ = barrier_rows(state, np.array([[200.0, 0.0, 8.0]]), [0.0, 0.0], cfg)
    assert np.all(A_far == 0) and np.all(b_far == -np.inf)


def test_the_separation_rows_are_the_gaps_rate_of_change_with_the_other_auv_going_on():
    cfg = SafetyFilterConfig(separation_m=3.0, lookahead_m=0.5, rate_per_s=0.3)
    # Head on: AUV 0 at x = 0 heading +x, AUV 1 at x = 4 heading -x; their look-ahead points are 3 m apart.
    state = np.array([[0.0, 0.0, 0.0, 0, 0, 0], [4.0, 0.0, np.pi, 0, 0, 0]])
    still = np.zeros((2, 2))
    A, b, h = separation_rows(state, still, [0.0, 0.0], cfg)
    assert h[0, 1] == pytest.approx(0.0) and np.all(b.diagonal() == -np.inf)
    np.testing.assert_allclose(A[0, 1], [-1.0, 0.0], atol=1e-12)  # closing in at v
    # The other going on towards AUV 0 at 1 m/s: AUV 0 must back off at 1 m/s, which v >= 0 cannot.
    _, b_moving, _ = separation_rows(state, np.array([[0.0, 0.0], [-1.0, 0.0]]), [0.0, 0.0], cfg)
    assert b_moving[0, 1] == pytest.approx(1.0)
    # Finite difference along AUV 0's u = (v, w), AUV 1 still.
    u, dt = np.array([1.1, -0.6]), 1e-6
    moved = state.copy()
    moved[0, :3] = [u[0] * dt, 0.0, u[1] * dt]
    _, _, h1 = separation_rows(moved, still, [0.0, 0.0], cfg)
    assert (h1[0, 1] - h[0, 1]) / dt == pytest.approx(A[0, 1] @ u, abs=1e-5)


def test_the_filter_holds_two_auvs_driven_at_each_other_apart():
    class HeadOn:
        name = "head-on"

        def reset(self, env):
            pass

        def act(self, obs, world):
            return np.array([[2.4, 0.0], [2.4, 0.0]])

    class World:
        auv_state = np.array([[0.0, 0.0, 0.0, 2.0, 0, 0], [6.0, 0.0, np.pi, 2.0, 0, 0]])
        auv_vel_xy = np.zeros((2, 2))
        obstacles = np.zeros((0, 3))
        current_xy = np.zeros(2)

    class Env:
        possible_agents = ["auv_0", "auv_1"]

        @staticmethod
        def action_space(agent):
            from gymnasium.spaces import Box
            return Box(LOW.astype(np.float32), HIGH.astype(np.float32))

    class Told(HeadOn):
        def observe_applied(self, action):
            self.told = action

    f = SafetyFilter(Told())
    f.reset(Env())
    u = f.act(None, World())
    A, b, _ = separation_rows(World.auv_state, World.auv_vel_xy, World.current_xy, f.config)
    assert np.all(np.einsum("ikd,id->ik", A, u) >= b - 1e-9)  # every pair's condition holds
    assert np.all(u[:, 0] < 2.4) and f.interventions == 2  # both slowed, as little as the condition needs
    assert f.separation_interventions == 2 and f.obstacle_interventions == 0 and list(f.last_barriers) == [2, 2]
    # the wrapped policy is told what the AUVs got (an MPC measures its input-rate term from it)
    np.testing.assert_array_equal(f.policy.told, u)


def test_the_filter_keeps_a_policy_blind_to_obstacles_out_of_the_danger_zone():
    env = make_env("4", 2, sim="sim2", randomize=True)
    blind = metrics(rollout(env, make_policy("pursuit"), seed=400_000))
    assert blind["danger_time_s"] > 10.0  # pursuit knows nothing of obstacles
    filtered = make_policy("cbf:pursuit")
    assert filtered.name == "pursuit+cbf"
    rec = rollout(env, filtered, seed=400_000)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit"
    assert m["danger_time_s"] == 0.0 and m["min_obstacle_distance"] > 8.0
    assert m["min_distance_mean"] < 13.0  # it still tracks the target
    assert int(rec.extras["cbf_interventions"][0]) == filtered.interventions > 0
    # Every change has a failed condition behind it: an obstacle's, another AUV's, or both.
    obstacle, separation = (int(rec.extras[f"cbf_{k}_interventions"][0]) for k in ("obstacle", "separation"))
    assert obstacle == filtered.obstacle_interventions > 0
    assert max(obstacle, separation) <= filtered.interventions <= obstacle + separation


def test_bad_settings_are_refused():
    for bad in (0.0, -1.0, math.inf, True, "8"):
        with pytest.raises(ValueError, match="keep_m must be a finite number > 0"):
            SafetyFilterConfig(keep_m=bad)
    with pytest.raises(ValueError, match="applied once"):
        make_policy("cbf:cbf:apf")
    with pytest.raises(ValueError, match="needs an argument"):
        make_policy("cbf")
    with pytest.raises(ValueError, match="policy must be one of"):
        SafetyFilter(make_policy("cbf:nonsense"))


def test_a_filtered_learned_policy_is_checked_against_the_env_as_the_policy_alone():
    """cbf:madac:pretrained for a scenario and N with no shipped weights is refused before any episode,
    with the policy's own message, as madac:pretrained alone is."""
    from fisher.cli import main
    alone = main(["evaluate", "--policy", "madac:pretrained", "--scenario", "1", "--agents", "5", "--episodes", "1",
                  "--quiet"])
    filtered = main(["evaluate", "--policy", "cbf:madac:pretrained", "--scenario", "1", "--agents", "5",
                     "--episodes", "1", "--quiet"])
    assert alone == filtered == 2
