"""Physics and numerics of fisher.dynamics."""
import control as ct
import numpy as np
import pytest
import torch

from fisher.dynamics.discretize import casadi_step_function, discretize, step_auvs
from fisher.dynamics.fossen import (closed_loop_model, coriolis_matrix, damping_matrix, fossen_model,
                                    kinetic_energy, mass_matrix, restoring_matrix, rotation_j)
from fisher.dynamics.linearize import linearize
from fisher.dynamics.params import REMUS100, LowLevelParams, VehicleParams

RNG = np.random.default_rng(0)


def random_states(n, rng=RNG):
    x = np.zeros((n, 6))
    x[:, :2] = rng.uniform(-50, 50, (n, 2))
    x[:, 2] = rng.uniform(-np.pi, np.pi, n)
    x[:, 3] = rng.uniform(-0.5, 2.4, n)
    x[:, 4] = rng.uniform(-0.5, 0.5, n)
    x[:, 5] = rng.uniform(-1, 1, n)
    return x


def test_remus_mass_matrix_matches_spec():
    np.testing.assert_allclose(np.diag(mass_matrix()), [31.87, 60.47, 7.454], atol=1e-3)


def test_component_rhs_equals_matrix_form():
    f = fossen_model().f
    p = VehicleParams(g_x_n_per_m=0.3, g_y_n_per_m=0.2, g_psi_nm_per_rad=0.1)
    fg = fossen_model(p).f
    for x in random_states(20):
        u = RNG.uniform(-30, 30, 2)
        c = RNG.uniform(-0.3, 0.3, 2)
        for params, fun in ((REMUS100, f), (p, fg)):
            nu = x[3:]
            tau = np.array([u[0], 0.0, u[1]])
            nudot = np.linalg.solve(mass_matrix(params), tau - coriolis_matrix(nu, params) @ nu
                                    - damping_matrix(nu, params) @ nu - restoring_matrix(params) @ x[:3])
            etadot = rotation_j(x[2]) @ nu + np.array([c[0], c[1], 0.0])
            np.testing.assert_allclose(np.array(fun(x, u, c)).ravel(), np.r_[etadot, nudot], rtol=1e-12, atol=1e-12)


def test_coriolis_is_skew_symmetric():
    for x in random_states(10):
        C = coriolis_matrix(x[3:])
        np.testing.assert_allclose(C, -C.T, atol=1e-12)


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_kinetic_energy_never_grows_without_thrust_or_current(method):
    x = random_states(64)
    ke = kinetic_energy(x[:, 3:])
    for _ in range(400):
        x = step_auvs(x, np.zeros((64, 2)), (0.0, 0.0), dt_s=0.08, method=method, ll=None)
        ke_new = kinetic_energy(x[:, 3:])
        assert np.all(ke_new <= ke + 1e-12)
        ke = ke_new
    assert np.all(ke < 0.05 * kinetic_energy(random_states(64, np.random.default_rng(0))[:, 3:]) + 1e-9)


@pytest.mark.parametrize("thrust", [5.0, 20.0, 45.0])
def test_steady_surge_speed_is_damping_balance(thrust):
    p = REMUS100
    x = np.zeros((1, 6))
    for _ in range(3000):  # 240 s, twelve surge time constants
        x = step_auvs(x, np.array([[thrust, 0.0]]), ll=None)
    u_ss = (-p.d_u + np.sqrt(p.d_u ** 2 + 4 * p.d_uu * thrust)) / (2 * p.d_uu)
    assert x[0, 3] == pytest.approx(u_ss, rel=1e-6)
    assert abs(x[0, 4]) < 1e-12 and abs(x[0, 5]) < 1e-12


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize("closed", [True, False])
def test_numpy_and_torch_steps_equal_casadi(method, closed):
    ll = LowLevelParams() if closed else None
    F = casadi_step_function(0.08, method, ll=ll)
    x = random_states(200)
    a = np.c_[RNG.uniform(0, 2.4, 200), RNG.uniform(-1, 1, 200)] if closed else RNG.uniform(-40, 40, (200, 2))
    c = RNG.uniform(-0.3, 0.3, (200, 2))
    ref = np.array(F.map(200)(x.T, a.T, c.T)).T
    np.testing.assert_allclose(step_auvs(x, a, c, method=method, ll=ll), ref, rtol=0, atol=1e-9)
    tor = step_auvs(torch.tensor(x), torch.tensor(a), torch.tensor(c), method=method, ll=ll, backend="torch")
    np.testing.assert_allclose(tor.numpy(), ref, rtol=0, atol=1e-9)


def test_lowlevel_respects_limits_and_velocity_lags_command():
    ll = LowLevelParams()
    x = np.zeros((1, 6))
    speeds = []
    for _ in range(100):
        x = step_auvs(x, np.array([[2.4, 0.0]]))
        speeds.append(x[0, 3])
    speeds = np.array(speeds)
    assert speeds[0] < 0.2  # saturated thrust: far below the 2.4 m/s command after one step
    assert np.all(np.diff(speeds) > 0)
    assert speeds[-1] == pytest.approx(2.4, abs=0.02)
    F = closed_loop_model().controller
    for s in random_states(100):
        tau = np.array(F(s, [RNG.uniform(0, 2.4), RNG.uniform(-1, 1)])).ravel()
        assert ll.x_min_n - 1e-12 <= tau[0] <= ll.x_max_n + 1e-12
        assert abs(tau[1]) <= ll.n_max_nm + 1e-12


def _central_difference(fun, x, u, c, eps=1e-6):
    nx, nu = len(x), len(u)
    A, B = np.zeros((nx, nx)), np.zeros((nx, nu))
    for i in range(nx):
        d = np.zeros(nx)
        d[i] = eps
        A[:, i] = (np.array(fun(x + d, u, c)) - np.array(fun(x - d, u, c))).ravel() / (2 * eps)
    for i in range(nu):
        d = np.zeros(nu)
        d[i] = eps
        B[:, i] = (np.array(fun(x, u + d, c)) - np.array(fun(x, u - d, c))).ravel() / (2 * eps)
    return A, B


@pytest.mark.parametrize("closed", [False, True])
def test_linearize_matches_finite_differences(closed):
    model = closed_loop_model() if closed else fossen_model()
    disc = discretize(model, 0.08)
    for x in random_states(10):
        x[3] = abs(x[3]) + 0.3  # away from |u| = 0, where D(v) has a kink
        u = np.array([1.2, 0.3]) if closed else np.array([20.0, 2.0])
        c = np.array([0.1, -0.05])
        for m, fun in ((model, model.f), (disc, disc.F)):
            A, B = linearize(m, x, u, c)
            Af, Bf = _central_difference(fun, x, u, c)
            np.testing.assert_allclose(A, Af, atol=1e-6)
            np.testing.assert_allclose(B, Bf, atol=1e-6)


def test_linearize_matches_python_control():
    model = fossen_model()
    f = model.f
    sys = ct.nlsys(lambda t, x, u, params: np.array(f(x, u, [0, 0])).ravel(), None,
                   inputs=2, outputs=6, states=6, name="fossen")
    x0 = np.array([3.0, -2.0, 0.4, 1.5, 0.05, 0.1])
    u0 = np.array([25.0, 1.0])
    lin = ct.linearize(sys, x0, u0)
    A, B = linearize(model, x0, u0)
    np.testing.assert_allclose(A, lin.A, atol=1e-5)
    np.testing.assert_allclose(B, lin.B, atol=1e-5)


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="method"):
        discretize(fossen_model(), 0.08, "midpoint")
    with pytest.raises(ValueError, match="dt_s"):
        discretize(fossen_model(), -1.0)
    with pytest.raises(ValueError, match="x must have 6"):
        linearize(fossen_model(), np.zeros(5), np.zeros(2))
    with pytest.raises(ValueError, match="mass_kg"):
        VehicleParams(mass_kg=-1)
