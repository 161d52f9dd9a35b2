"""The target EKF: statistical consistency on a synthetic truth, accuracy in the env.

The Monte-Carlo tests simulate exactly the filter's models (a CV target with
white acceleration, range/bearing fixes with Gaussian noise), so the averaged
NEES and NIS must sit inside their chi-square bounds; a filter that misstates
the noise, mishandles the bearing or has a wrong Jacobian lands outside them
(one test checks that the bounds do reject a filter whose sigmas are off by 3).
"""
import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from scipy.stats import chi2

from fisher import make_env
from fisher.sim.estimation import (EKFConfig, TargetEKF, cv_process_noise, cv_transition, range_bearing,
                                range_bearing_jacobian, target_features, wrap_angle)
from fisher.experts.pursuit import PursuitPolicy

DT = 0.08  # 12.5 Hz
SIGMA_R, SIGMA_B = 0.1, 0.01  # m, rad
Q_TRUE = 0.05  # m^2/s^3, the truth's white acceleration (the filter assumes the same)
M_RUNS, N_STEPS, BURN_IN = 50, 200, 50
# Three sensors in formation with the target's mean velocity, at 12, 15 and 18 m from its start.
SENSOR_OFFSETS = np.array([[12 * math.cos(2.4), 12 * math.sin(2.4)],
                           [15 * math.cos(-2.4), 15 * math.sin(-2.4)],
                           [18 * math.cos(0.3), 18 * math.sin(0.3)]])


def _monte_carlo(filter_config: EKFConfig, seed: int = 0):
    """M runs of a CV target (1.2 m/s, random heading) seen by the three sensors.

    Returns NEES (M, T), NIS (M, T, 3) and the errors truth - estimate (M, T, 4).
    """
    rng = np.random.default_rng(seed)
    F, Lq = cv_transition(DT), np.linalg.cholesky(cv_process_noise(DT, Q_TRUE))
    n_s = len(SENSOR_OFFSETS)
    nees, nis, err = np.zeros((M_RUNS, N_STEPS)), np.zeros((M_RUNS, N_STEPS, n_s)), np.zeros((M_RUNS, N_STEPS, 4))
    for m in range(M_RUNS):
        heading = rng.uniform(-math.pi, math.pi)
        v0 = 1.2 * np.array([math.cos(heading), math.sin(heading)])
        x = np.array([0.0, 0.0, *v0])
        ekf = TargetEKF(filter_config)
        for k in range(N_STEPS + 1):
            if k > 0:
                x = F @ x + Lq @ rng.standard_normal(4)
            sensors = SENSOR_OFFSETS + v0 * (k * DT)
            d = x[:2] - sensors
            z = np.column_stack([np.hypot(d[:, 0], d[:, 1]) + SIGMA_R * rng.standard_normal(n_s),
                                 wrap_angle(np.arctan2(d[:, 1], d[:, 0]) + SIGMA_B * rng.standard_normal(n_s)),
                                 np.ones(n_s)])
            if k == 0:
                ekf.reset(sensors, z)
                continue
            xe, P = ekf.step(sensors, z)
            e = x - xe
            nees[m, k - 1] = e @ np.linalg.solve(P, e)
            nis[m, k - 1] = ekf.nis()
            err[m, k - 1] = e
    return nees, nis, err


def _chi2_bounds(dof: int, n: int):
    """Two-sided 95 % bounds of the mean of n independent chi-square(dof) draws."""
    return chi2.ppf(0.025, n * dof) / n, chi2.ppf(0.975, n * dof) / n


def _rmse(e):
    return math.sqrt(np.mean(np.sum(np.asarray(e) ** 2, axis=-1)))


@pytest.fixture(scope="module")
def consistent_run():
    return _monte_carlo(EKFConfig(dt_s=DT, accel_psd_m2ps3=Q_TRUE, sigma_range_m=SIGMA_R, sigma_bearing_rad=SIGMA_B))


# ------------------------------------------------------------ Monte Carlo
def test_nees_is_inside_its_chi_square_bounds(consistent_run):
    nees = consistent_run[0][:, BURN_IN:]
    lo, hi = _chi2_bounds(4, M_RUNS)
    avg = nees.mean(axis=0)  # over the runs, per step
    inside = np.mean((avg >= lo) & (avg <= hi))
    print(f"\nNEES (M={M_RUNS}): mean {nees.mean():.3f} (4 expected); per-step average in "
          f"[{lo:.2f}, {hi:.2f}] at {100 * inside:.1f} % of the steps")
    # 95 % expected; neighbouring steps are strongly correlated, so the fraction wanders: allow 80 %.
    assert inside >= 0.80
    assert lo <= nees.mean() <= hi


def test_nis_is_inside_its_chi_square_bounds(consistent_run):
    nis = consistent_run[1][:, BURN_IN:]  # (M, T, sensors)
    n = M_RUNS * nis.shape[2]  # the sequential innovations of one step are independent too
    lo, hi = _chi2_bounds(2, n)
    avg = nis.mean(axis=(0, 2))
    inside = np.mean((avg >= lo) & (avg <= hi))
    print(f"\nNIS ({n} per step): mean {nis.mean():.3f} (2 expected); per-step average in "
          f"[{lo:.2f}, {hi:.2f}] at {100 * inside:.1f} % of the steps")
    assert inside >= 0.80
    assert lo <= nis.mean() <= hi


def test_synthetic_rmse_is_small(consistent_run):
    err = consistent_run[2][:, BURN_IN:]
    pos, vel = _rmse(err[..., :2]), _rmse(err[..., 2:])
    print(f"\nsynthetic RMSE: position {pos:.4f} m, velocity {vel:.4f} m/s")
    # One fix alone is about 0.1-0.18 m off; fusing three over time must do much better.
    assert pos < 0.1
    assert vel < 0.3


def test_bounds_reject_a_filter_that_trusts_the_sonar_too_much():
    nees, nis, _ = _monte_carlo(EKFConfig(dt_s=DT, accel_psd_m2ps3=Q_TRUE, sigma_range_m=SIGMA_R / 3,
                                          sigma_bearing_rad=SIGMA_B / 3), seed=1)
    assert nees[:, BURN_IN:].mean() > _chi2_bounds(4, M_RUNS)[1]
    assert nis[:, BURN_IN:].mean() > _chi2_bounds(2, M_RUNS * len(SENSOR_OFFSETS))[1]


# ------------------------------------------------------------ pieces
def test_jacobian_matches_finite_differences():
    x, s, h = np.array([3.0, -7.0, 1.0, 0.5]), np.array([-5.0, 4.0]), 1e-6
    num = np.column_stack([(range_bearing(x + h * e, s) - range_bearing(x - h * e, s)) / (2 * h) for e in np.eye(4)])
    assert np.allclose(range_bearing_jacobian(x, s), num, atol=1e-7)


def test_bearing_residual_is_wrapped_across_pi():
    # Target due west of the sensor: the bearing noise flips between +pi and -pi.
    ekf = TargetEKF(EKFConfig())
    sensor = np.array([[12.0, 0.0]])
    ekf.reset(sensor, [[12.0, math.pi - 0.005, 1.0]])
    for k in range(50):
        b = -math.pi + 0.005 if k % 2 == 0 else math.pi - 0.005
        x, _ = ekf.step(sensor, [[12.0, b, 1.0]])
        assert abs(ekf.innovations[0, 1]) < 0.05
    assert np.hypot(*x[:2]) < 0.05


def test_waits_for_the_first_detection_and_ignores_undetected_rows():
    ekf = TargetEKF(EKFConfig())
    auv = np.array([[0.0, 0.0], [0.0, 10.0]])
    assert ekf.reset(auv, [[30.0, 0.0, 0.0], [31.0, 0.0, 0.0]]) == (None, None) and not ekf.initialized
    assert ekf.step(auv, [[30.0, 0.0, 0.0], [31.0, 0.0, 0.0]]) == (None, None)
    # AUV 1 detects a target at (10, 10); AUV 0's row says 0 and carries a wild range that must be ignored.
    x, P = ekf.step(auv, [[99.0, 1.0, 0.0], [10.0, 0.0, 1.0]])
    assert np.allclose(x, [10.0, 10.0, 0.0, 0.0]) and len(ekf.innovations) == 0
    assert np.allclose(P[:2, :2], np.diag([0.1 ** 2, (10 * 0.01) ** 2]))
    x, _ = ekf.step(auv, [[math.hypot(10, 10), math.pi / 4, 1.0], [10.0, 0.0, 0.0]])
    assert list(ekf.innovation_sensors) == [0]


def test_features_use_the_kernel_heading_frame():
    # AUV at (1, 2) heading +90 deg: a target 3 m to the north is 3 m straight ahead (+x').
    f = target_features(np.array([1.0, 5.0, 1.0, 0.0]), np.array([[1.0, 2.0, math.pi / 2, 0, 0, 0]]),
                        np.array([[0.0, 1.0]]))
    assert np.allclose(f, [[3.0, 0.0, -1.0, -1.0]])


# ------------------------------------------------------------ environment
def test_ekf_env_tracks_the_target_and_feeds_the_observation():
    env = make_env("1", 2, sim="sim2", target_source="ekf", seed=0)
    ref = make_env("1", 2, sim="sim2", seed=0)  # same episode with the raw sonar fixes
    obs, info = env.reset()
    ref.reset()
    pol = PursuitPolicy()
    pol.reset(env)
    est_err, raw_err = [], []
    for k in range(300):
        act = dict(zip(env.possible_agents, pol.act(None, env.world())))
        obs, _, term, trunc, info = env.step(act)
        obs_ref, *_ = ref.step(act)
        w = env.world()
        x, P = info["auv_0"]["target_estimate"], info["auv_0"]["target_covariance"]
        assert P.shape == (4, 4) and np.all(np.linalg.eigvalsh(P) > 0)
        feats = target_features(x, w.auv_state, w.auv_vel_xy)
        for i, a in enumerate(env.possible_agents):
            assert np.allclose(obs[a][:4], feats[i], atol=1e-5)
            # ... and agree, up to the noise, with the kernel's own (raw-fix, Doppler) target entries
            # (the velocity once the filter, started at rest, has caught up).
            n_cmp = 4 if k >= 50 else 2
            assert np.abs(obs[a][:n_cmp] - obs_ref[a][:n_cmp]).max() < 0.6
            # Everything past the target entries is untouched, and the trajectories agree.
            assert np.array_equal(obs[a][4:], obs_ref[a][4:])
        est_err.append(x[:2] - w.target_pos)
        m = info["auv_0"]["target_measurement"]
        raw_err.append(w.auv_state[0, :2] + m[0] * np.array([math.cos(m[1]), math.sin(m[1])]) - w.target_pos)
        assert not (term["auv_0"] or trunc["auv_0"])
    est, raw = _rmse(est_err[50:]), _rmse(raw_err[50:])
    print(f"\nenv scenario 1, N=2, 300 steps: EKF position RMSE {est:.4f} m (AUV 0's raw fix {raw:.4f} m)")
    assert est < 0.2
    assert est < 0.6 * raw


def test_ekf_env_passes_the_pettingzoo_api():
    parallel_api_test(make_env("4", 2, sim="sim2", target_source="ekf", seed=3), num_cycles=50)


def test_target_source_is_validated():
    with pytest.raises(ValueError, match="target_source.*sim2"):
        make_env("1", 2, sim="sim1", target_source="ekf")
    with pytest.raises(ValueError, match=r"target_source must be one of \('true', 'ekf'\)"):
        make_env("1", 2, sim="sim2", target_source="kalman")
