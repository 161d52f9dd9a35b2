"""Target estimator: an extended Kalman filter fusing every AUV's sonar fix.

In sim2 each AUV i that detects the target (true distance <= r_c = 25.03 m)
gets a range and a world-frame bearing with Gaussian noise
(``EnvConfig.sigma_range_m``, ``sigma_bearing_rad``), taken from its own,
known, position.  :class:`TargetEKF` fuses them into one estimate of the
target state

    x = [x_m, y_m, vx_mps, vy_mps]   (world frame)

with a constant-velocity (CV) model driven by white acceleration.  The target
really moves at constant speed (0.8 to 1.5 m/s) along smooth curves; a turn is
an unmodelled acceleration of v^2 / R, which the process noise absorbs.

The measurements of one control step are fused SEQUENTIALLY, one filterpy
``update`` per detecting AUV with that AUV's position in h(x) and its Jacobian.
Their noises are independent, so this equals the stacked update, while each
update stays 2-dimensional and yields its own innovation (for NIS checks).

The environment's observation also carries a noisy target relative velocity
(Doppler, ``sigma_velocity_mps``); the filter ignores it: its range/bearing
track alone gives the velocity, and the Doppler channel is not exposed in
``infos[agent]["target_measurement"]``.

:func:`target_features` turns the estimate into the first four observation
entries of every AUV (relative position and velocity in the AUV's heading
frame), which ``make_env(..., target_source="ekf")`` uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from fisher.dynamics.angles import wrap_angle  # to [-pi, pi), re-exported for the tests
from fisher.table1 import DT_S


# A noise-free sensor (sigma 0) would make R singular; the filter then uses these floors.
_MIN_SIGMA_RANGE_M = 1e-4
_MIN_SIGMA_BEARING_RAD = 1e-6


@dataclass(frozen=True)
class EKFConfig:
    """Parameters of :class:`TargetEKF`.

    dt_s: filter period (the control period, 0.08 s at 12.5 Hz).
    accel_psd_m2ps3: spectral density q of the white acceleration of the CV
        model, per axis, in m^2/s^3.  The velocity then random-walks by
        sqrt(q) m/s per sqrt(s); 0.05 covers the turns of the scenario paths
        (v^2 / R of about 0.1 m/s^2) without letting the sonar noise through.
    sigma_range_m, sigma_bearing_rad: measurement noise (1 sigma) the filter
        assumes; :meth:`from_env` copies the environment's.
    init_velocity_sigma_mps: 1-sigma spread, per axis, of the initial velocity
        (initialised at 0: the first fix says nothing about the velocity); 1 m/s
        covers target speeds up to 1.5 m/s.
    """

    dt_s: float = DT_S
    accel_psd_m2ps3: float = 0.05
    sigma_range_m: float = 0.1
    sigma_bearing_rad: float = 0.01
    init_velocity_sigma_mps: float = 1.0

    def __post_init__(self):
        for name in ("dt_s", "accel_psd_m2ps3", "sigma_range_m", "sigma_bearing_rad", "init_velocity_sigma_mps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def from_env(cls, env_config, **overrides) -> "EKFConfig":
        """The filter for an :class:`~fisher.sim.config.EnvConfig`: its period and
        sonar noise (floored at tiny positive values if the env is noise-free)."""
        kw = dict(dt_s=env_config.dt_s,
                  sigma_range_m=max(env_config.sigma_range_m, _MIN_SIGMA_RANGE_M),
                  sigma_bearing_rad=max(env_config.sigma_bearing_rad, _MIN_SIGMA_BEARING_RAD))
        kw.update(overrides)
        return cls(**kw)


def cv_transition(dt: float) -> np.ndarray:
    """F (4, 4) of the constant-velocity model over dt seconds."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def cv_process_noise(dt: float, q: float) -> np.ndarray:
    """Q (4, 4) of continuous white acceleration of density q (m^2/s^3) per axis,
    integrated over dt: per axis q [[dt^3/3, dt^2/2], [dt^2/2, dt]] on (pos, vel)."""
    Q = np.zeros((4, 4))
    for p, v in ((0, 2), (1, 3)):
        Q[p, p] = q * dt ** 3 / 3.0
        Q[p, v] = Q[v, p] = q * dt ** 2 / 2.0
        Q[v, v] = q * dt
    return Q


def range_bearing(x: np.ndarray, sensor_xy: np.ndarray) -> np.ndarray:
    """h(x): [range_m, world bearing_rad] of the target state x (4,) seen from sensor_xy (2,)."""
    dx, dy = x[0] - sensor_xy[0], x[1] - sensor_xy[1]
    return np.array([math.hypot(dx, dy), math.atan2(dy, dx)])


def range_bearing_jacobian(x: np.ndarray, sensor_xy: np.ndarray) -> np.ndarray:
    """dh/dx (2, 4) at x; the measurement does not depend on the velocity."""
    dx, dy = x[0] - sensor_xy[0], x[1] - sensor_xy[1]
    r2 = max(dx * dx + dy * dy, 1e-12)  # a target on the sensor has no defined bearing
    r = math.sqrt(r2)
    return np.array([[dx / r, dy / r, 0.0, 0.0],
                     [-dy / r2, dx / r2, 0.0, 0.0]])


def range_bearing_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """z - h(x) with the bearing difference wrapped to [-pi, pi)."""
    y = np.asarray(z, float) - hx
    y[1] = wrap_angle(y[1])
    return y


class TargetEKF:
    """CV extended Kalman filter of the target from range/bearing fixes of N AUVs.

    Usage: ``reset(auv_xy, meas)`` once per episode, then ``step(auv_xy, meas)``
    every control period; both take

    auv_xy (N, 2): the AUVs' true positions in m (the sensor positions);
    meas (N, 3): per AUV (range_m, world bearing_rad, detected flag), as in
        ``infos[agent]["target_measurement"]``; rows with flag 0 are ignored.

    The filter starts at the first detection: from the first detecting AUV's
    fix (polar to Cartesian, its covariance linearised), velocity 0 with
    ``init_velocity_sigma_mps``; the other fixes of that instant are then
    fused as ordinary updates.  Until then ``initialized`` is False and ``x``,
    ``P`` are None.  After each call ``innovations`` (K, 2),
    ``innovation_covariances`` (K, 2, 2) and ``innovation_sensors`` (K,)
    hold the K updates of that call (for NIS: see :meth:`nis`).
    """

    def __init__(self, config: EKFConfig = EKFConfig()):
        self.config = config
        self._F = cv_transition(config.dt_s)
        self._Q = cv_process_noise(config.dt_s, config.accel_psd_m2ps3)
        self._R = np.diag([config.sigma_range_m ** 2, config.sigma_bearing_rad ** 2])
        self._kf = None
        self._clear_innovations()

    # ------------------------------------------------------------ state
    @property
    def initialized(self) -> bool:
        return self._kf is not None

    @property
    def x(self) -> np.ndarray | None:
        """Estimate (4,) [x_m, y_m, vx_mps, vy_mps], a copy; None before the first detection."""
        return None if self._kf is None else self._kf.x.copy()

    @property
    def P(self) -> np.ndarray | None:
        """Covariance (4, 4) of :attr:`x` (m^2, m^2/s, m^2/s^2), a copy; None before the first detection."""
        return None if self._kf is None else self._kf.P.copy()

    def nis(self) -> np.ndarray:
        """Normalised innovation squared y' S^-1 y (K,) of the last call's K updates (chi-square, 2 dof)."""
        if len(self.innovations) == 0:
            return np.zeros(0)
        return np.einsum("ki,kij,kj->k", self.innovations, np.linalg.inv(self.innovation_covariances),
                         self.innovations)

    # ---------------------------------------------------------- filtering
    def reset(self, auv_xy, meas):
        """Forget the track and start from these fixes (if any AUV detects).

        Returns (x (4,), P (4, 4)), or (None, None) when no AUV detects yet.
        """
        self._kf = None
        self._clear_innovations()
        return self._fuse(*self._check(auv_xy, meas))

    def step(self, auv_xy, meas):
        """Predict one period, then fuse the fixes of every detecting AUV in turn.

        Returns (x (4,), P (4, 4)), or (None, None) before the first detection.
        """
        auv_xy, meas = self._check(auv_xy, meas)
        self._clear_innovations()
        if self._kf is not None:
            self._kf.predict()
        return self._fuse(auv_xy, meas)

    def _fuse(self, auv_xy, meas):
        detecting = np.flatnonzero(meas[:, 2] > 0.5)
        if self._kf is None and len(detecting):
            self._start(auv_xy[detecting[0]], meas[detecting[0]])
            detecting = detecting[1:]
        innov, covs = [], []
        for i in detecting:
            self._kf.update(meas[i, :2], range_bearing_jacobian, range_bearing, R=self._R,
                            args=(auv_xy[i],), hx_args=(auv_xy[i],), residual=range_bearing_residual)
            innov.append(np.asarray(self._kf.y, float).reshape(2))
            covs.append(np.array(self._kf.S, float))
        if innov:
            self.innovations, self.innovation_covariances = np.array(innov), np.array(covs)
            self.innovation_sensors = np.asarray(detecting, dtype=np.int64)
        return self.x, self.P

    def _start(self, sensor_xy, z):
        """Initialise from one fix: p = s + r (cos b, sin b), P_pos = J R J'."""
        r, b = float(z[0]), float(z[1])
        c, s = math.cos(b), math.sin(b)
        J = np.array([[c, -r * s], [s, r * c]])
        kf = ExtendedKalmanFilter(dim_x=4, dim_z=2)
        # A flat (4,) state: filterpy's update adds K y of shape (4,), which would broadcast against (4, 1).
        kf.x = np.array([sensor_xy[0] + r * c, sensor_xy[1] + r * s, 0.0, 0.0])
        kf.P = np.zeros((4, 4))
        kf.P[:2, :2] = J @ self._R @ J.T
        kf.P[2:, 2:] = np.eye(2) * self.config.init_velocity_sigma_mps ** 2
        kf.F, kf.Q, kf.R = self._F.copy(), self._Q.copy(), self._R.copy()
        self._kf = kf

    def _clear_innovations(self):
        self.innovations = np.zeros((0, 2))
        self.innovation_covariances = np.zeros((0, 2, 2))
        self.innovation_sensors = np.zeros(0, dtype=np.int64)

    @staticmethod
    def _check(auv_xy, meas):
        auv_xy = np.asarray(auv_xy, dtype=float)
        meas = np.asarray(meas, dtype=float)
        if auv_xy.ndim != 2 or auv_xy.shape[1] != 2 or meas.shape != (len(auv_xy), 3):
            raise ValueError(f"auv_xy must be (N, 2) and meas (N, 3); got {auv_xy.shape} and {meas.shape}")
        return auv_xy, meas


def nees(truth, estimate, covariance) -> np.ndarray:
    """Normalised estimation error squared e' P^-1 e, e = truth - estimate.

    truth, estimate (..., D) (e.g. [x_m, y_m, vx_mps, vy_mps]); covariance
    (..., D, D) of the estimate.  Returns (...): chi-square with D degrees of
    freedom for a consistent filter.  NaN where the estimate or its covariance
    is NaN (the env's ``target_estimate`` before the first detection).
    """
    e = np.asarray(truth, float) - np.asarray(estimate, float)
    P = np.asarray(covariance, float)
    if P.shape != e.shape + e.shape[-1:]:
        raise ValueError(f"covariance must have shape {e.shape + e.shape[-1:]} for errors of shape {e.shape}; "
                         f"got {P.shape}")
    bad = np.isnan(e).any(axis=-1) | np.isnan(P).any(axis=(-2, -1))
    P_ok = np.where(bad[..., None, None], np.eye(e.shape[-1]), P)
    e_ok = np.where(bad[..., None], 0.0, e)
    out = np.einsum("...i,...i->...", e_ok, np.linalg.solve(P_ok, e_ok[..., None])[..., 0])
    return np.where(bad, np.nan, out)


def chi2_interval(dof: int, n_runs: int = 1, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided ``confidence`` interval of the mean of ``n_runs`` independent
    chi-square(dof) draws: where the run-averaged NEES (dof = 4) or NIS (dof = 2)
    of a consistent filter lies at that rate.  (0.48, 11.14) for dof 4, one run."""
    from scipy.stats import chi2  # here: scipy.stats takes a while to import, and every env imports this module
    if dof < 1 or n_runs < 1 or not 0 < confidence < 1:
        raise ValueError(f"need dof >= 1, n_runs >= 1 and 0 < confidence < 1; got {dof}, {n_runs}, {confidence}")
    tail = 0.5 * (1.0 - confidence)
    return float(chi2.ppf(tail, n_runs * dof) / n_runs), float(chi2.ppf(1.0 - tail, n_runs * dof) / n_runs)


def target_features(estimate: np.ndarray, auv_state: np.ndarray, auv_vel_xy: np.ndarray) -> np.ndarray:
    """The target part of every AUV's observation (N, 4) from an estimate.

    estimate (4,) [x_m, y_m, vx_mps, vy_mps]; auv_state (N, >=3) with
    [x_m, y_m, psi_rad, ...]; auv_vel_xy (N, 2) over-ground velocity in m/s.
    Row i is (est_pos - p_i, est_vel - v_i) rotated into AUV i's heading frame
    by -psi_i, the kernel's convention: x' = c x + s y, y' = -s x + c y.
    """
    est = np.asarray(estimate, dtype=float)
    auv_state = np.asarray(auv_state, dtype=float)
    c, s = np.cos(auv_state[:, 2]), np.sin(auv_state[:, 2])
    dp = est[:2] - auv_state[:, :2]
    dv = est[2:4] - np.asarray(auv_vel_xy, dtype=float)
    return np.stack([c * dp[:, 0] + s * dp[:, 1], -s * dp[:, 0] + c * dp[:, 1],
                     c * dv[:, 0] + s * dv[:, 1], -s * dv[:, 0] + c * dv[:, 1]], axis=1)
