"""The 3-DOF Fossen AUV model, written once.

State x = [x_m, y_m, psi_rad, u_mps, v_mps, r_radps] (world position and yaw,
body-frame velocity *through the water*); input tau = [X_n, N_nm] (surge force,
yaw moment: the vehicle is underactuated, sway force Y = 0); parameter
c = [cx_mps, cy_mps], a world-frame irrotational ocean current.

    eta'  = J(psi) nu_r + [cx, cy, 0]
    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r + G eta = [X, 0, N]

For an irrotational current this relative-velocity form is exact (Fossen 2011,
Sec. 10.3).  :func:`make_rhs` writes the right-hand side component by component
on an "ops" namespace, so the same lines give the CasADi symbolic model, the
numpy and torch batch steps and the numba kernel of the simulator.  The matrix
form (:func:`mass_matrix`, :func:`coriolis_matrix`, :func:`damping_matrix`) is
kept for readers and MPC, and a test checks that both agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from fisher.dynamics.params import REMUS100, LowLevelParams, VehicleParams

NX = 6  # state size
NU = 2  # input size (X, N)
NC = 2  # current size (cx, cy)


def _np_clip(x, lo, hi):
    return np.minimum(np.maximum(x, lo), hi)


def _math_clip(x, lo, hi):
    return min(max(x, lo), hi)


def _torch_ops():
    import torch
    return SimpleNamespace(cos=torch.cos, sin=torch.sin, abs=torch.abs,
                           clip=lambda x, lo, hi: torch.clamp(x, lo, hi))


NUMPY_OPS = SimpleNamespace(cos=np.cos, sin=np.sin, abs=np.abs, clip=_np_clip)
CASADI_OPS = SimpleNamespace(cos=ca.cos, sin=ca.sin, abs=ca.fabs,
                             clip=lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi))
# Python scalars; numba compiles closures over these builtins.
MATH_OPS = SimpleNamespace(cos=math.cos, sin=math.sin, abs=abs, clip=_math_clip)


def make_rhs(params: VehicleParams = REMUS100, ops=NUMPY_OPS):
    """Return rhs(x, y, psi, u, v, r, X, N, cx, cy) -> 6 derivatives.

    Works elementwise: scalars, numpy/torch arrays of any common shape, or
    CasADi symbols, depending on ``ops``.
    """
    m11, m22, m33 = params.m11, params.m22, params.m33
    d_u, d_v, d_r = params.d_u, params.d_v, params.d_r
    d_uu, d_vv, d_rr = params.d_uu, params.d_vv, params.d_rr
    g_x, g_y, g_psi = params.g_x_n_per_m, params.g_y_n_per_m, params.g_psi_nm_per_rad
    cos, sin, fabs = ops.cos, ops.sin, ops.abs

    def rhs(x, y, psi, u, v, r, X, N, cx, cy):
        c, s = cos(psi), sin(psi)
        # C(nu) nu for diagonal M: [-m22 v r, m11 u r, (m22 - m11) u v]; the
        # last entry is the Munk moment that makes a moving hull turn broadside.
        du = (X + m22 * v * r - (d_u + d_uu * fabs(u)) * u - g_x * x) / m11
        dv = (-m11 * u * r - (d_v + d_vv * fabs(v)) * v - g_y * y) / m22
        dr = (N + (m11 - m22) * u * v - (d_r + d_rr * fabs(r)) * r - g_psi * psi) / m33
        return (c * u - s * v + cx, s * u + c * v + cy, r, du, dv, dr)

    return rhs


def make_lowlevel(params: VehicleParams = REMUS100, ll: LowLevelParams = LowLevelParams(), ops=NUMPY_OPS):
    """Return lowlevel(u, v, r, v_des, w_des) -> (X_n, N_nm) within the thrust limits.

    Feedback-linearising speed and yaw-rate loops: cancel damping and Coriolis,
    then a first-order response with time constants ll.tau_u_s, ll.tau_r_s.
    """
    m11, m22, m33 = params.m11, params.m22, params.m33
    d_u, d_r, d_uu, d_rr = params.d_u, params.d_r, params.d_uu, params.d_rr
    ku, kr = 1.0 / ll.tau_u_s, 1.0 / ll.tau_r_s
    x_lo, x_hi, n_max = ll.x_min_n, ll.x_max_n, ll.n_max_nm
    fabs, clip = ops.abs, ops.clip

    def lowlevel(u, v, r, v_des, w_des):
        X = m11 * ku * (v_des - u) + (d_u + d_uu * fabs(u)) * u - m22 * v * r
        N = m33 * kr * (w_des - r) + (d_r + d_rr * fabs(r)) * r - (m11 - m22) * u * v
        return clip(X, x_lo, x_hi), clip(N, -n_max, n_max)

    return lowlevel


# ---------------------------------------------------------------- matrix form
def mass_matrix(params: VehicleParams = REMUS100) -> np.ndarray:
    """M = M_RB + M_A (3, 3), kg and kg m^2."""
    return np.diag([params.m11, params.m22, params.m33])


def coriolis_matrix(nu, params: VehicleParams = REMUS100):
    """C(nu) = C_RB(nu) + C_A(nu) (3, 3) for nu = [u, v, r]; CasADi or numpy input."""
    u, v = nu[0], nu[1]
    m11, m22 = params.m11, params.m22
    z = 0 * u
    return _mat([[z, z, -m22 * v], [z, z, m11 * u], [m22 * v, -m11 * u, z]], nu)


def damping_matrix(nu, params: VehicleParams = REMUS100):
    """D(nu) = D_lin + D_quad(|nu|) (3, 3), diagonal."""
    u, v, r = nu[0], nu[1], nu[2]
    p = params
    f = ca.fabs if isinstance(nu, (ca.SX, ca.MX)) else np.abs
    z = 0 * u
    return _mat([[p.d_u + p.d_uu * f(u), z, z], [z, p.d_v + p.d_vv * f(v), z],
                 [z, z, p.d_r + p.d_rr * f(r)]], nu)


def restoring_matrix(params: VehicleParams = REMUS100) -> np.ndarray:
    """G (3, 3) acting on eta; zero unless a mooring-like term is configured."""
    return np.diag([params.g_x_n_per_m, params.g_y_n_per_m, params.g_psi_nm_per_rad])


def rotation_j(psi):
    """Kinematic rotation J(psi) (3, 3) from body to world frame."""
    if isinstance(psi, (ca.SX, ca.MX)):
        c, s = ca.cos(psi), ca.sin(psi)
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _mat(rows, like):
    if isinstance(like, (ca.SX, ca.MX)):
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    return np.array(rows, dtype=float)


# ------------------------------------------------------------ CasADi models
@dataclass(frozen=True)
class Model:
    """A continuous-time model x' = f(x, u, c) as a CasADi Function.

    ``f`` maps (x (nx,), u (nu,), c (2,)) to x' (nx,).  ``input_names`` says
    what u is: thrust (X, N) for the open-loop Fossen model, (v_des, w_des) for
    the model closed by the low-level controller.
    """

    f: ca.Function
    nx: int
    nu: int
    input_names: tuple[str, ...]
    params: VehicleParams
    lowlevel: LowLevelParams | None = None
    # Closed loop only: the open-loop plant and the controller (x, a) -> tau,
    # so that a discrete step can hold tau constant over the period, as the
    # 12.5 Hz digital controller does.
    plant: ca.Function | None = None
    controller: ca.Function | None = None


def fossen_model(params: VehicleParams = REMUS100) -> Model:
    """Open-loop Fossen model, u = [X_n, N_nm]."""
    x, u, c = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("c", NC)
    rhs = make_rhs(params, CASADI_OPS)
    xdot = ca.vertcat(*rhs(*[x[i] for i in range(NX)], u[0], u[1], c[0], c[1]))
    f = ca.Function("fossen", [x, u, c], [xdot], ["x", "u", "c"], ["xdot"])
    return Model(f, NX, NU, ("X_n", "N_nm"), params)


def closed_loop_model(params: VehicleParams = REMUS100, ll: LowLevelParams = LowLevelParams()) -> Model:
    """Fossen model under the low-level controller, u = [v_des_mps, w_des_radps].

    The thrust saturation makes it nonsmooth; linearise it only where the
    controller is inside its limits.
    """
    plant = fossen_model(params).f
    x, a, c = ca.SX.sym("x", NX), ca.SX.sym("a", NU), ca.SX.sym("c", NC)
    X, N = make_lowlevel(params, ll, CASADI_OPS)(x[3], x[4], x[5], a[0], a[1])
    controller = ca.Function("lowlevel", [x, a], [ca.vertcat(X, N)], ["x", "a"], ["tau"])
    f = ca.Function("fossen_ll", [x, a, c], [plant(x, controller(x, a), c)], ["x", "u", "c"], ["xdot"])
    return Model(f, NX, NU, ("v_des_mps", "w_des_radps"), params, ll, plant, controller)


def kinetic_energy(nu, params: VehicleParams = REMUS100):
    """Kinetic energy 0.5 nu^T M nu (J) of nu (..., 3) = [u, v, r] through the water."""
    nu = np.asarray(nu, dtype=float)
    m = np.array([params.m11, params.m22, params.m33])
    return 0.5 * np.sum(m * nu * nu, axis=-1)
