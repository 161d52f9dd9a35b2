"""The largest control period for which the discrete AUV step is stable.

The simulator advances each Fossen AUV by one RK4 or forward-Euler step per
control period dt, with the low-level controller's thrust computed at the
start of the period and held over it (:func:`fisher.dynamics.discretize.discrete_step_expr`,
the same step the numba kernel runs).  Too long a period makes that map
unstable and the state runs off to inf/NaN within a few steps.
:func:`max_stable_dt` computes the bound from the model; it is not a rule of
thumb.

Method
------
Operating envelope: surge speeds u in [0, v_max] and turn rates r in
[-w_max, w_max] (a 9 x 9 grid, ends included), each with sway v = 0 and with
the sway speed at which the hull settles in that turn
(m11 u r + (d_v + d_vv |v|) v = 0).  A period dt is stable when both hold:

(a) Linear stability at the trim points.  At each envelope state, with the
    command (v_des, w_des) = (u, r) that holds it, the exact Jacobian (CasADi
    AD) of the discrete map x+ = F_dt(x, a) has every eigenvalue inside the
    unit circle.  These eigenvalues are the per-step growth factors of small
    errors: they combine the closed-loop eigenvalues, the stability region of
    RK4 or Euler and the zero-order hold of the digital controller.  (The
    continuous-time test "closed-loop eigenvalue times dt inside the stability
    region" misses the hold: inside an RK4 period the held thrust no longer
    cancels the quadratic yaw damping, and RK4 diverges near 0.3 s where that
    test allows 0.76 s; for Euler it allows 0.54 s, and Euler diverges near
    0.37 s, see (b).)  Position and heading are exact integrators (eigenvalue
    1) when the restoring terms g_* are zero; the test is then on the
    (u, v, r) block, otherwise on the whole 6 x 6 map.
(b) The envelope stays the envelope.  One step from any trim state of the
    envelope (v = v_eq), under any command of a 5 x 5 grid over the action
    box, ends with a surge speed and a turn rate the thrusters can hold (u
    between the speeds where full reverse and full forward thrust balance the
    drag, |r| up to the rate where the full yaw moment balances the yaw
    damping).  Beyond those the held thrust cannot balance the quadratic
    damping, whose explicit integration is then violently unstable: with
    Euler and dt > tau_r the yaw loop overshoots its command
    (r+ - w = (1 - dt / tau_r)(r - w)) into that region, which is how Euler
    diverges long before (a) fails.  (Only trim states: from a turn with
    v = 0 the Munk moment of the sway that builds up pushes r a few percent
    past w_max within the period in the exact dynamics too.)

The bound is the first dt, scanning up from 1 ms in steps of 10 %, at which (a)
or (b) fails somewhere, refined by bisection to 1e-5 relative: the largest dt
below which every dt passes.

For the REMUS 100 defaults (v_max 2.4 m/s, w_max 1 rad/s, tau_u 1 s,
tau_r 0.3 s, thrust limits 50 / -25 N, 40 N m) this gives 0.2671 s for RK4
(set by (a), at u = v_max, |r| = w_max) and 0.3082 s for Euler (set by (b),
the yaw overshoot).  Simulated, RK4 first diverges between 0.30 and 0.31 s and
Euler between 0.36 and 0.38 s (tests/test_divergence.py checks a margin
below and a factor above).  The result is cached per (vehicle, controller,
integrator, v_max, w_max): only the first call costs (about 0.15 s).
"""
from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from fisher.dynamics.discretize import INTEGRATORS, discrete_step_expr, make_step
from fisher.dynamics.fossen import NC, NUMPY_OPS, NX, closed_loop_model, make_lowlevel, make_rhs
from fisher.dynamics.params import REMUS100, LowLevelParams, VehicleParams
from fisher.table1 import V_MAX_MPS, W_MAX_RADPS

_H_START_S = 1e-3  # first period tried
_H_STOP_S = 100.0  # stable up to here counts as "no bound" (inf)
_H_GROWTH = 1.1
_REL_TOL = 1e-5
_UNIT_TOL = 1e-9  # |lambda| <= 1 + this counts as stable (round-off on marginal modes)
_N_GRID = 9  # envelope states per axis
_N_COMMANDS = 5  # commands per axis of the action box, for (b)


def sway_equilibrium_mps(params: VehicleParams, u_mps, r_radps):
    """Sway speed v (m/s) at which m11 u r + (d_v + d_vv |v|) v = 0 (steady turn)."""
    b = -params.m11 * np.asarray(u_mps, float) * np.asarray(r_radps, float)  # = (d_v + d_vv |v|) v
    if params.d_vv == 0.0:
        return b / params.d_v
    mag = (-params.d_v + np.sqrt(params.d_v ** 2 + 4.0 * params.d_vv * np.abs(b))) / (2.0 * params.d_vv)
    return np.sign(b) * mag


def _balance_speed(force: float, d_lin: float, d_quad: float) -> float:
    """x >= 0 with (d_lin + d_quad x) x = force >= 0: where a thrust balances the drag."""
    if d_quad == 0.0:
        return force / d_lin
    return (-d_lin + math.sqrt(d_lin * d_lin + 4.0 * d_quad * force)) / (2.0 * d_quad)


def holdable_limits(params: VehicleParams, ll: LowLevelParams) -> tuple[float, float, float]:
    """(u_min, u_max, r_max): the surge speeds (m/s) at which full reverse and full
    forward thrust balance the drag, and the turn rate (rad/s) at which the full
    yaw moment balances the yaw damping (no sway)."""
    u_max = _balance_speed(ll.x_max_n, params.d_u, params.d_uu)
    u_min = -_balance_speed(-ll.x_min_n, params.d_u, params.d_uu)
    r_max = _balance_speed(ll.n_max_nm, params.d_r, params.d_rr)
    return u_min, u_max, r_max


def operating_envelope(params: VehicleParams, v_max_mps: float, w_max_radps: float, n_grid: int = _N_GRID):
    """(states (K, 6), commands (K, 2)) of the envelope in the module docstring:
    trim states and the command (v_des, w_des) = (u, r) holding each."""
    u, r = np.meshgrid(np.linspace(0.0, v_max_mps, n_grid), np.linspace(-w_max_radps, w_max_radps, n_grid))
    u, r = u.ravel(), r.ravel()
    v_eq = sway_equilibrium_mps(params, u, r)
    states = np.zeros((2 * u.size, NX))
    states[:, 3] = np.concatenate([u, u])
    states[:, 4] = np.concatenate([np.zeros_like(u), v_eq])
    states[:, 5] = np.concatenate([r, r])
    commands = np.column_stack([states[:, 3], states[:, 5]])
    return states, commands


@lru_cache(maxsize=None)
def _jacobian_function(params: VehicleParams, ll: LowLevelParams, method: str) -> ca.Function:
    """J(x, a, h) = dF_h/dx of the closed-loop discrete step (no current: it only shifts x, y)."""
    model = closed_loop_model(params, ll)
    x, a, h = ca.SX.sym("x", NX), ca.SX.sym("a", 2), ca.SX.sym("h")
    xn = discrete_step_expr(model, x, a, ca.DM.zeros(NC), h, method)
    return ca.Function("dF_dx", [x, a, h], [ca.jacobian(xn, x)])


def spectral_radius(params: VehicleParams, ll: LowLevelParams, method: str, dt_s: float,
                    states: np.ndarray, commands: np.ndarray) -> np.ndarray:
    """(K,) largest |eigenvalue| of dF/dx at each state/command pair, period dt_s
    (of the (u, v, r) block when the restoring terms are zero)."""
    k = states.shape[0]
    J = np.array(_jacobian_function(params, ll, method).map(k)(states.T, commands.T, float(dt_s)))
    J = J.reshape(NX, k, NX).transpose(1, 0, 2)  # (K, 6, 6); the map puts the blocks side by side
    restoring = params.g_x_n_per_m or params.g_y_n_per_m or params.g_psi_nm_per_rad
    block = J if restoring else J[:, 3:, 3:]
    return np.abs(np.linalg.eigvals(block)).max(axis=1)


def stays_holdable(params: VehicleParams, ll: LowLevelParams, method: str, dt_s: float,
                   v_max_mps: float, w_max_radps: float) -> bool:
    """Criterion (b): one step from every trim state of the envelope under every
    command of the action-box grid ends inside :func:`holdable_limits`."""
    states, _ = operating_envelope(params, v_max_mps, w_max_radps)
    states = states[states.shape[0] // 2:]  # the trim states (v = v_eq), see the module docstring
    vd, wd = np.meshgrid(np.linspace(0.0, v_max_mps, _N_COMMANDS), np.linspace(-w_max_radps, w_max_radps, _N_COMMANDS))
    s = np.repeat(states, vd.size, axis=0)
    a0, a1 = np.tile(vd.ravel(), len(states)), np.tile(wd.ravel(), len(states))
    rhs = make_rhs(params, NUMPY_OPS)
    X, N = make_lowlevel(params, ll, NUMPY_OPS)(s[:, 3], s[:, 4], s[:, 5], a0, a1)
    with np.errstate(all="ignore"):
        nxt = make_step(rhs, dt_s, method)(tuple(s.T), X, N, 0.0, 0.0)
    u_min, u_max, r_max = holdable_limits(params, ll)
    u, r = nxt[3], nxt[5]
    slack = 1e-9
    return bool(np.all((u >= u_min - slack) & (u <= u_max + slack) & (np.abs(r) <= r_max + slack)))


def is_stable(params: VehicleParams, ll: LowLevelParams, method: str, dt_s: float,
              v_max_mps: float, w_max_radps: float) -> bool:
    """Whether period dt_s passes both criteria of the module docstring."""
    states, commands = operating_envelope(params, v_max_mps, w_max_radps)
    rho = spectral_radius(params, ll, method, dt_s, states, commands)
    return bool(np.all(rho <= 1.0 + _UNIT_TOL)) and stays_holdable(params, ll, method, dt_s, v_max_mps,
                                                                    w_max_radps)


@lru_cache(maxsize=None)
def max_stable_dt(params: VehicleParams = REMUS100, ll: LowLevelParams = LowLevelParams(),
                  method: str = "rk4", v_max_mps: float = V_MAX_MPS, w_max_radps: float = W_MAX_RADPS) -> float:
    """Largest control period (s) for which the discrete closed-loop AUV step is
    stable on the operating envelope (speeds 0..v_max_mps, turn rates within
    w_max_radps); math.inf if stable up to 100 s.

    See the module docstring for the method.  Cached: only the first call for
    a given vehicle, controller, integrator and envelope costs anything.
    """
    if method not in INTEGRATORS:
        raise ValueError(f"method must be one of {INTEGRATORS}, got {method!r}")
    for name, value in (("v_max_mps", v_max_mps), ("w_max_radps", w_max_radps)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")

    def stable(h: float) -> bool:
        return is_stable(params, ll, method, h, v_max_mps, w_max_radps)

    lo, hi = 0.0, _H_START_S
    while stable(hi):
        lo, hi = hi, hi * _H_GROWTH
        if hi > _H_STOP_S:
            return math.inf
    while hi - lo > _REL_TOL * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo
