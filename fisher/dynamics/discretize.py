"""Discretisation of the Fossen model: RK4 (default) and the paper's forward Euler.

The input (thrust, or the low-level command) and the current are held
constant over one control period dt (zero-order hold).  :func:`make_step`
builds the same integrator on any ops namespace, so the CasADi Function, the
numpy/torch batch step and the numba kernel of the simulator share one
definition.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from fisher.dynamics.fossen import (CASADI_OPS, NC, NUMPY_OPS, NX, Model, make_lowlevel, make_rhs)
from fisher.dynamics.params import REMUS100, LowLevelParams, VehicleParams
from fisher.table1 import DT_S

INTEGRATORS = ("rk4", "euler")


def _check_method(method: str) -> None:
    if method not in INTEGRATORS:
        raise ValueError(f"method must be one of {INTEGRATORS}, got {method!r}")


def make_step(rhs, dt_s: float, method: str = "rk4"):
    """Return step(s, X, N, cx, cy) -> next state tuple for a component rhs.

    ``s`` is a tuple of the 6 state components (scalars or arrays).
    """
    _check_method(method)
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    h = float(dt_s)

    def euler(s, X, N, cx, cy):
        k = rhs(s[0], s[1], s[2], s[3], s[4], s[5], X, N, cx, cy)
        return (s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2],
                s[3] + h * k[3], s[4] + h * k[4], s[5] + h * k[5])

    def rk4(s, X, N, cx, cy):
        k1 = rhs(s[0], s[1], s[2], s[3], s[4], s[5], X, N, cx, cy)
        a = 0.5 * h
        k2 = rhs(s[0] + a * k1[0], s[1] + a * k1[1], s[2] + a * k1[2],
                 s[3] + a * k1[3], s[4] + a * k1[4], s[5] + a * k1[5], X, N, cx, cy)
        k3 = rhs(s[0] + a * k2[0], s[1] + a * k2[1], s[2] + a * k2[2],
                 s[3] + a * k2[3], s[4] + a * k2[4], s[5] + a * k2[5], X, N, cx, cy)
        k4 = rhs(s[0] + h * k3[0], s[1] + h * k3[1], s[2] + h * k3[2],
                 s[3] + h * k3[3], s[4] + h * k3[4], s[5] + h * k3[5], X, N, cx, cy)
        w = h / 6.0
        return (s[0] + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
                s[1] + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
                s[2] + w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]),
                s[3] + w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]),
                s[4] + w * (k1[4] + 2 * k2[4] + 2 * k3[4] + k4[4]),
                s[5] + w * (k1[5] + 2 * k2[5] + 2 * k3[5] + k4[5]))

    return rk4 if method == "rk4" else euler


@dataclass(frozen=True)
class DiscreteModel:
    """x+ = F(x, u, c) over one period ``dt_s`` as a CasADi Function."""

    F: ca.Function
    nx: int
    nu: int
    dt_s: float
    method: str
    continuous: Model


def discrete_step_expr(model: Model, x, u, c, h, method: str = "rk4"):
    """x+ of one period ``h`` as a CasADi expression of the symbols x, u, c (and h,
    which may be a number or a symbol), with the input held over the period.

    For a closed-loop model the low-level controller's thrust is computed once
    at the start of the period and held (the 12.5 Hz digital controller), as in
    the simulator kernel; :func:`discretize` and
    :func:`fisher.dynamics.stability.max_stable_dt` both build on it.
    """
    _check_method(method)
    f = model.f
    if model.controller is not None:
        # Digital low-level control: tau is computed once and held over dt.
        tau = model.controller(x, u)
        plant = model.plant
        def f(xx, _u, cc):
            return plant(xx, tau, cc)
    if method == "euler":
        return x + h * f(x, u, c)
    k1 = f(x, u, c)
    k2 = f(x + 0.5 * h * k1, u, c)
    k3 = f(x + 0.5 * h * k2, u, c)
    k4 = f(x + h * k3, u, c)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def discretize(model: Model, dt_s: float = DT_S, method: str = "rk4") -> DiscreteModel:
    """Discretise a continuous :class:`Model` (open or closed loop) with ZOH input."""
    _check_method(method)
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    x, u, c = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("c", NC)
    xn = discrete_step_expr(model, x, u, c, dt_s, method)
    F = ca.Function(f"{model.f.name()}_{method}", [x, u, c], [xn], ["x", "u", "c"], ["x_next"])
    return DiscreteModel(F, model.nx, model.nu, float(dt_s), method, model)


def step_auvs(states, actions, current_xy=(0.0, 0.0), dt_s: float = DT_S, method: str = "rk4",
              params: VehicleParams = REMUS100, ll: LowLevelParams | None = LowLevelParams(),
              backend: str = "numpy"):
    """Step many AUVs at once.

    states: (..., 6) [x, y, psi, u, v, r]; actions: (..., 2), the low-level
    command (v_des_mps, w_des_radps), or thrust (X_n, N_nm) when ``ll`` is None;
    current_xy: broadcastable to (..., 2), m/s.  backend "numpy" takes and returns
    numpy arrays, "torch" takes and returns torch tensors.  Returns (..., 6).
    """
    if backend == "numpy":
        ops, xp = NUMPY_OPS, np
        states, actions = np.asarray(states, float), np.asarray(actions, float)
        current_xy = np.asarray(current_xy, float)
    elif backend == "torch":
        import torch

        from fisher.dynamics.fossen import _torch_ops
        ops, xp = _torch_ops(), torch
        current_xy = torch.as_tensor(current_xy, dtype=states.dtype)
    else:
        raise ValueError(f"backend must be 'numpy' or 'torch', got {backend!r}")
    if states.shape[-1] != NX or actions.shape[-1] != 2:
        raise ValueError(f"states must be (..., 6) and actions (..., 2); got {tuple(states.shape)}, "
                         f"{tuple(actions.shape)}")
    step = make_step(make_rhs(params, ops), dt_s, method)
    s = tuple(states[..., i] for i in range(NX))
    if ll is None:
        X, N = actions[..., 0], actions[..., 1]
    else:
        X, N = make_lowlevel(params, ll, ops)(s[3], s[4], s[5], actions[..., 0], actions[..., 1])
    out = step(s, X, N, current_xy[..., 0], current_xy[..., 1])
    return xp.stack(out, -1) if backend == "numpy" else xp.stack(out, dim=-1)


def casadi_step_function(dt_s: float = DT_S, method: str = "rk4", params: VehicleParams = REMUS100,
                         ll: LowLevelParams | None = LowLevelParams()) -> ca.Function:
    """The discrete closed-loop (or open-loop when ``ll`` is None) step as a CasADi Function."""
    from fisher.dynamics.fossen import closed_loop_model, fossen_model
    model = fossen_model(params) if ll is None else closed_loop_model(params, ll)
    return discretize(model, dt_s, method).F


__all__ = ["INTEGRATORS", "DiscreteModel", "discretize", "discrete_step_expr", "make_step", "step_auvs",
           "casadi_step_function",
           "CASADI_OPS"]
