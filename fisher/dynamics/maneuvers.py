"""Standard manoeuvres of one AUV: a command sequence, and the steady turning circle.

These run the simulator's own step (:func:`fisher.dynamics.discretize.step_auvs`:
RK4 or Euler, the digital low-level controller with its thrust limits), so
what they measure is what the sim2 vehicle does, saturation included.  SI
units throughout: m, s, rad, m/s, rad/s, N, N m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fisher.dynamics.discretize import step_auvs
from fisher.dynamics.fossen import NX
from fisher.dynamics.params import REMUS100, LowLevelParams, VehicleParams
from fisher.table1 import DT_S

# Steady turning diameter (m) of a real REMUS 100 at about 1.5 m/s with 10-30 deg
# of rudder, from Prestero's (2001) coefficients (SPEC.md, "Model realism"):
# the yardstick for the sim2 vehicle's turn at the paper's w_max.
REMUS100_TURNING_DIAMETER_M = (8.0, 13.0)


def simulate(commands, state0=None, dt_s: float = DT_S, method: str = "rk4", params: VehicleParams = REMUS100,
             ll: LowLevelParams | None = LowLevelParams(), current_xy=(0.0, 0.0)) -> np.ndarray:
    """States (T+1, 6) [x_m, y_m, psi_rad, u_mps, v_mps, r_radps] of one AUV.

    commands (T, 2): one command per period ``dt_s`` (s), the low-level
    command [v_des_mps, w_des_radps], or thrust [X_n, N_nm] when ``ll`` is
    None.  state0 (6,): the start (default: at rest at the origin, heading 0).
    current_xy (2,): a constant world-frame current (m/s).  Row 0 is state0,
    row k the state after k periods.
    """
    commands = np.asarray(commands, float)
    if commands.ndim != 2 or commands.shape[1] != 2:
        raise ValueError(f"commands must have shape (T, 2); got {commands.shape}")
    x = np.zeros(NX) if state0 is None else np.asarray(state0, float).reshape(-1)
    if x.shape != (NX,):
        raise ValueError(f"state0 must have {NX} entries; got {x.shape}")
    out = np.empty((len(commands) + 1, NX))
    out[0] = x
    for k, a in enumerate(commands):
        out[k + 1] = step_auvs(out[k], a, current_xy, dt_s, method, params, ll)
    return out


@dataclass(frozen=True)
class TurningCircle:
    """The steady turn of one AUV under a constant command (see :func:`turning_circle`).

    speed_cmd_mps, turn_rate_cmd_radps: the command held.
    diameter_m: diameter of the circle fitted (least squares) to the path of
        the last full revolution.
    u_mps, v_mps, r_radps: body velocities at the end (steady state); v is the
        sideslip the turn causes.
    drift_rad: atan2(v, u), course minus heading.
    path_xy (K, 2): the positions (m) of that last revolution.
    """

    speed_cmd_mps: float
    turn_rate_cmd_radps: float
    diameter_m: float
    u_mps: float
    v_mps: float
    r_radps: float
    drift_rad: float
    path_xy: np.ndarray


def _fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (2,) and radius of the least-squares (Kasa) circle through points (K, 2)."""
    A = np.column_stack([2.0 * xy, np.ones(len(xy))])
    b = np.sum(xy * xy, axis=1)
    (cx, cy, c), *_ = np.linalg.lstsq(A, b, rcond=None)
    return np.array([cx, cy]), math.sqrt(c + cx * cx + cy * cy)


def turning_circle(speed_cmd_mps: float, turn_rate_cmd_radps: float, dt_s: float = DT_S, method: str = "rk4",
                   params: VehicleParams = REMUS100, ll: LowLevelParams = LowLevelParams(),
                   settle_s: float = 30.0) -> TurningCircle:
    """Fly the constant command (v_des m/s, w_des rad/s != 0) from straight running
    at v_des and measure the steady turn.

    The vehicle settles for ``settle_s`` seconds (tens of the loops' time
    constants), then flies one more full revolution at the turn rate it has
    reached; the circle is fitted to that revolution.  Where the thrust limits
    stop the low-level loops from reaching the command the measured turn is
    the saturated one.  No current.
    """
    if not (speed_cmd_mps > 0 and turn_rate_cmd_radps != 0 and math.isfinite(turn_rate_cmd_radps)):
        raise ValueError(f"need speed_cmd_mps > 0 and a finite turn_rate_cmd_radps != 0; got "
                         f"{speed_cmd_mps}, {turn_rate_cmd_radps}")
    if not settle_s > 0:
        raise ValueError(f"settle_s must be > 0, got {settle_s}")
    cmd = np.array([speed_cmd_mps, turn_rate_cmd_radps], float)
    start = np.array([0.0, 0.0, 0.0, speed_cmd_mps, 0.0, 0.0])
    settle = simulate(np.tile(cmd, (int(math.ceil(settle_s / dt_s)), 1)), start, dt_s, method, params, ll)
    r_ss = settle[-1, 5]
    if abs(r_ss) < 1e-6:
        raise ValueError(f"the vehicle does not turn under ({speed_cmd_mps}, {turn_rate_cmd_radps})")
    steps = int(math.ceil(2.0 * math.pi / abs(r_ss) / dt_s)) + 1  # one full revolution, closed
    rev = simulate(np.tile(cmd, (steps, 1)), settle[-1], dt_s, method, params, ll)
    _, radius = _fit_circle(rev[:, :2])
    u, v, r = rev[-1, 3:]
    return TurningCircle(float(speed_cmd_mps), float(turn_rate_cmd_radps), 2.0 * radius, float(u), float(v),
                         float(r), math.atan2(v, u), rev[:, :2].copy())


__all__ = ["REMUS100_TURNING_DIAMETER_M", "TurningCircle", "simulate", "turning_circle"]
