"""NEES and its chi-square interval (fisher.sim.estimation), and recording the
EKF's estimate with rollout(info_keys=...): what a user needs to check the filter."""
import numpy as np
import pytest

from fisher import make_env
from fisher.data.rollout import rollout
from fisher.experts.pursuit import PursuitPolicy
from fisher.sim.estimation import chi2_interval, nees


def _random_spd(rng, n, d):
    L = rng.standard_normal((n, d, d))
    return L @ L.transpose(0, 2, 1) + 0.1 * np.eye(d)


def test_nees_is_the_quadratic_form():
    rng = np.random.default_rng(0)
    P = _random_spd(rng, 20, 4)
    truth, est = rng.standard_normal((20, 4)), rng.standard_normal((20, 4))
    expect = [(t - e) @ np.linalg.inv(p) @ (t - e) for t, e, p in zip(truth, est, P)]
    np.testing.assert_allclose(nees(truth, est, P), expect, rtol=1e-10)
    assert nees(truth[0], est[0], P[0]).shape == ()


def test_nees_is_nan_before_the_first_estimate():
    rng = np.random.default_rng(1)
    P = _random_spd(rng, 3, 4)
    est = rng.standard_normal((3, 4))
    est[0] = np.nan
    P[1] = np.nan
    out = nees(np.zeros((3, 4)), est, P)
    assert np.isnan(out[0]) and np.isnan(out[1]) and np.isfinite(out[2])
    with pytest.raises(ValueError, match="covariance"):
        nees(np.zeros((3, 4)), est, P[:, :2, :2])


def test_chi2_interval_values_and_coverage():
    lo, hi = chi2_interval(4)
    assert (lo, hi) == pytest.approx((0.4844, 11.143), abs=1e-3)
    lo50, hi50 = chi2_interval(4, n_runs=50)
    assert lo < lo50 < 4 < hi50 < hi  # averaging narrows the band around the dof
    # Errors drawn from the stated covariance: the run-averaged NEES falls inside the
    # 95 % interval at close to 95 % of the trials.
    rng = np.random.default_rng(2)
    n_trials, n_runs = 400, 10
    P = _random_spd(rng, 1, 4)[0]
    e = rng.standard_normal((n_trials, n_runs, 4)) @ np.linalg.cholesky(P).T
    avg = nees(e, np.zeros(4), np.broadcast_to(P, (n_trials, n_runs, 4, 4))).mean(axis=1)
    lo, hi = chi2_interval(4, n_runs)
    assert 0.92 <= np.mean((avg >= lo) & (avg <= hi)) <= 0.98
    with pytest.raises(ValueError):
        chi2_interval(0)


def test_rollout_records_the_ekf_estimate():
    env = make_env("1", 2, sim="sim2", seed=0, target_source="ekf")
    rec = rollout(env, PursuitPolicy(), seed=0, info_keys=("target_estimate", "target_covariance"))
    est, cov = rec.extras["info_target_estimate"], rec.extras["info_target_covariance"]
    T1 = rec.n_steps + 1
    assert est.shape == (T1, 2, 4) and cov.shape == (T1, 2, 4, 4)
    np.testing.assert_array_equal(est[:, 0], est[:, 1])  # one shared filter
    truth = np.concatenate([rec.target_pos, rec.target_vel], axis=1)
    ok = np.isfinite(est[:, 0, 0])
    assert ok[-1] and np.linalg.norm(est[-1, 0, :2] - truth[-1, :2]) < 1.0
    assert np.nanmean(nees(truth, est[:, 0], cov[:, 0])) < 20  # consistent to within the turns' model error


def test_rollout_names_an_unknown_info_key():
    env = make_env("1", 2, sim="sim2", seed=0)  # target_source "true": no estimate in the infos
    with pytest.raises(ValueError, match="target_estimate"):
        rollout(env, PursuitPolicy(), seed=0, info_keys=("target_estimate",))
