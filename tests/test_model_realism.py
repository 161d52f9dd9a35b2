"""The model-realism facts the docs state (SPEC.md, README "Model realism",
fisher/dynamics/params.py), measured with fisher.dynamics.maneuvers."""
import dataclasses
import math

import numpy as np
import pytest

from fisher.dynamics.fossen import closed_loop_model, fossen_model, make_lowlevel
from fisher.dynamics.linearize import linearize
from fisher.dynamics.maneuvers import REMUS100_TURNING_DIAMETER_M, simulate, turning_circle
from fisher.dynamics.params import REMUS100, LowLevelParams
from fisher.dynamics.stability import sway_equilibrium_mps
from fisher.table1 import DT_S, W_MAX_RADPS


def test_turning_circle_at_w_max_is_about_3_2_m_and_tighter_than_a_real_remus():
    tc = turning_circle(1.5, W_MAX_RADPS)
    assert tc.diameter_m == pytest.approx(3.2, abs=0.1)
    assert tc.diameter_m < REMUS100_TURNING_DIAMETER_M[0] / 2
    assert tc.r_radps == pytest.approx(W_MAX_RADPS, rel=1e-6)  # inside the thrust limits: the loop holds w_des
    assert tc.v_mps == pytest.approx(-0.49, abs=0.01)  # the sideslip of the docstring
    assert tc.drift_rad == pytest.approx(math.atan2(tc.v_mps, tc.u_mps))


@pytest.mark.parametrize("speed, turn", [(0.5, 1.0), (1.5, 0.3), (1.5, -0.6), (2.4, 0.2)])
def test_fitted_diameter_is_the_steady_state_formula(speed, turn):
    # A steady turn at ground speed |(u, v)| and rate r is a circle of diameter 2 |(u, v)| / |r|,
    # with v the sway balance of the turn (fisher.dynamics.stability.sway_equilibrium_mps).
    tc = turning_circle(speed, turn)
    v_eq = sway_equilibrium_mps(REMUS100, tc.u_mps, tc.r_radps)
    assert tc.v_mps == pytest.approx(float(v_eq), rel=1e-4)
    assert tc.diameter_m == pytest.approx(2 * math.hypot(tc.u_mps, v_eq) / abs(tc.r_radps), rel=1e-3)
    assert np.sign(tc.r_radps) == np.sign(turn)
    # The returned path is one closed revolution on that circle.
    assert np.linalg.norm(tc.path_xy[-1] - tc.path_xy[0]) < 0.1 * tc.diameter_m


def test_turning_circle_measures_the_saturated_turn():
    # At 2.4 m/s and 1 rad/s the surge force cannot hold the speed against the turn's drag.
    tc = turning_circle(2.4, 1.0)
    assert tc.u_mps < 2.0
    X, _ = make_lowlevel(REMUS100, LowLevelParams())(tc.u_mps, tc.v_mps, tc.r_radps, 2.4, 1.0)
    assert X == pytest.approx(LowLevelParams().x_max_n)


def test_simulate_speed_step_is_the_first_order_loop():
    ll = LowLevelParams()
    x = simulate(np.tile([0.5, 0.0], (100, 1)))  # a step small enough to stay off the thrust limit
    t = np.arange(101) * DT_S
    assert x.shape == (101, 6) and np.all(x[0] == 0)
    np.testing.assert_allclose(x[:, 3], 0.5 * (1 - np.exp(-t / ll.tau_u_s)), atol=0.02 * 0.5)
    assert np.all(x[:, 5] == 0) and np.all(x[:, 1] == 0)


def test_simulate_rejects_bad_shapes():
    with pytest.raises(ValueError, match="commands"):
        simulate(np.zeros(2))
    with pytest.raises(ValueError, match="state0"):
        simulate(np.zeros((3, 2)), state0=np.zeros(5))
    with pytest.raises(ValueError, match="turn_rate"):
        turning_circle(1.5, 0.0)


@pytest.mark.parametrize("speed, eig", [(0.5, 0.33), (1.5, 1.66), (2.4, 2.92)])
def test_open_loop_munk_instability(speed, eig):
    # Straight running, held by the thrust that balances the drag: one real eigenvalue of the
    # (u, v, r) block is positive (the Munk moment); with m22 = m11 there is no Munk moment and
    # the plant is stable; the low-level loops stabilise it.
    trim = make_lowlevel()(speed, 0.0, 0.0, speed, 0.0)
    A, _ = linearize(fossen_model(), [0, 0, 0, speed, 0, 0], trim)
    lam = np.linalg.eigvals(A[3:, 3:])
    assert lam.real.max() == pytest.approx(eig, abs=0.005)
    no_munk = dataclasses.replace(REMUS100, y_vdot_kg=REMUS100.x_udot_kg)  # m22 = m11
    A0, _ = linearize(fossen_model(no_munk), [0, 0, 0, speed, 0, 0], trim)
    assert np.linalg.eigvals(A0[3:, 3:]).real.max() < 0
    Acl, _ = linearize(closed_loop_model(), [0, 0, 0, speed, 0, 0], [speed, 0.0])
    assert np.linalg.eigvals(Acl[3:, 3:]).real.max() < 0
