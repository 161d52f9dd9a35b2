"""Waypoint tracker: make Fossen AUVs (sim2) follow reference paths planned in sim1.

The paper's sim2sim procedure lets an expert plan with particles in sim1 and
has a tracker drive the Fossen vehicles of sim2 along those paths.  This module
is that tracker: a gain-scheduled discrete LQR on the tracking error expressed
in the reference's path frame, with feed-forward of the reference motion and a
current estimate.

Reference and frame.  Each AUV gets, every step, a reference position p_r,
velocity v_r and acceleration a_r (world frame, over ground).  Under a current
c the vehicle has to move through the water with w = v_r - c, so the tracker
works with the water-relative reference: its speed V = |w|, course
theta = atan2(w) and turn rate omega = (w x a_r) / V^2.  With c known, the
position error obeys exactly the current-free error dynamics for that
water-relative reference (the current cancels from p' - p_r'), so one family of
current-free designs serves every current.

Equilibrium and feed-forward.  Flying a circle of (V, omega) the vehicle under
the low-level controller (which makes u -> v_des and r -> w_des) sideslips:
m11 u omega + (d_v + d_vv |v|) v = 0 with u^2 + v^2 = V^2, and its heading leads
its course by the drift angle: psi* = theta - atan2(v*, u*).  The feed-forward
command is (u* + tau_u dV/dt, omega): the equilibrium command plus what the
first-order surge loop needs to follow the reference's speed changes.

Error state (8,): [e_along_m, e_cross_m, e_heading_rad, du_mps, dv_mps,
dr_radps, z_along_ms, z_cross_ms]: the position error p - p_r rotated into the
course frame, heading minus psi*, body velocities minus the equilibrium ones,
and the time integral of the position error.  The integral is accumulated in
the world frame and rotated into the course frame, so in the course frame it
spins with the reference: that is the internal model of a world-fixed bias
(what is left of the current after the estimate), which a course-frame
integrator could not reject in turns.

Linearisation.  At each (V, omega) the discrete closed-loop Fossen model
(digital low-level controller, torque held over dt, same integrator as the
simulator) is linearised with :func:`fisher.dynamics.linearize.linearize`
about the relative equilibrium (heading theta = 0 without loss of
generality); the change to course-frame coordinates one step later is a
rotation by -omega dt.  dlqr gives K on a grid of V (0.3 to 2.4 m/s) and of
omega as a fraction of the largest turn rate the thrust limits allow at that
speed; the tracker interpolates K bilinearly.

Current.  The vehicle does not know the current, but it measures its velocity
over ground (DVL bottom track, ``auv_vel_xy``) and through the water (u, v in
``auv_state``); their difference, low-pass filtered, is the current estimate.
The integral action removes what the estimate misses (and suffices alone for
the default 0.15 m/s current: ``estimate_current=False``).

Flyable envelope.  A circle is flyable when its equilibrium thrust, moment and
turn-rate command stay within ``limit_fraction`` (85 %) of their limits: at
2.4 m/s that leaves only |omega| < 0.23 rad/s, up to 1.68 m/s the full
0.85 w_max.  The schedule spans that envelope; a reference beyond it gets the
nearest design and whatever the saturated commands achieve.

Large errors and slow references.  The linear design holds near the reference
and at water-relative speeds on the grid (>= 0.3 m/s).  Elsewhere (a start at
rest in a current, a reference that left the envelope, one that waits in
place) nonlinear guards take over, all inactive in the verified regime: the
position error is clipped to ``linear_radius_m`` before feedback (a bounded
approach angle, as in line-of-sight guidance, instead of both commands
saturating and the vehicle circling); the speed command is scaled by
max(cos(heading error), 0)^2 (turn before driving); the integral runs only
near the reference; and below 0.3 m/s the error frame turns from the
reference's course (ill-conditioned there) towards the vehicle's heading.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import control
import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.dynamics.discretize import discretize, step_auvs
from fisher.dynamics.fossen import closed_loop_model
from fisher.dynamics.linearize import linearize
from fisher.dynamics.params import REMUS100, LowLevelParams, VehicleParams
from fisher.table1 import DT_S, V_MAX_MPS, W_MAX_RADPS

NE = 8  # error-state size
ERROR_STATE_NAMES = ("e_along_m", "e_cross_m", "e_heading_rad", "du_mps", "dv_mps", "dr_radps",
                     "z_along_ms", "z_cross_ms")




# ------------------------------------------------------------------ config
@dataclass(frozen=True)
class TrackerConfig:
    """Weights and schedule of the :class:`WaypointTracker` (SI units).

    The LQR weights are Bryson scales: Q = diag(1 / scale^2) and likewise R,
    i.e. the error (or command deviation) each term tolerates before it costs
    one unit.  Smaller position scales track tighter at the price of larger
    commands; the command scales keep the corrections inside the action box.
    """

    along_scale_m: float = 0.05
    cross_scale_m: float = 0.05
    heading_scale_rad: float = 0.1
    surge_scale_mps: float = 0.5
    sway_scale_mps: float = 1.0
    yaw_rate_scale_radps: float = 0.5
    integral_scale_ms: float = 0.2
    speed_cmd_scale_mps: float = 0.3
    turn_cmd_scale_radps: float = 0.3
    # Schedule: design speeds (m/s) and the number of turn-rate nodes across
    # [-omega_feasible(V), +omega_feasible(V)].
    speeds_mps: tuple[float, ...] = tuple(round(0.3 + 0.15 * i, 6) for i in range(15))
    n_turn_nodes: int = 11
    # A circle is flyable when its equilibrium thrust, moment and turn-rate command
    # stay within this fraction of their limits, leaving the rest for the feedback.
    limit_fraction: float = 0.85
    # Current estimate: first-order low-pass time constant (s); False: integrators only.
    estimate_current: bool = True
    current_filter_s: float = 0.5
    # Anti-windup: the integral (m s) is held while a command saturates and clipped to this norm.
    integral_limit_ms: float = 2.0
    # Position errors are fed back (and integrated) clipped to this norm (m).  Beyond
    # it the commands stop growing: the vehicle closes a large gap at a bounded
    # approach angle, as line-of-sight guidance does, instead of saturating both
    # commands and circling.  Well above the errors of normal tracking.
    linear_radius_m: float = 0.5
    # The integral runs only while the heading is within this of its equilibrium (rad).
    integral_heading_rad: float = 0.5
    # Below this water-relative reference speed its course is undefined: the last one is
    # kept (it hardly matters: below the grid's first speed the error frame turns towards
    # the vehicle's heading anyway).
    min_course_speed_mps: float = 0.05

    def __post_init__(self):
        scales = ("along_scale_m", "cross_scale_m", "heading_scale_rad", "surge_scale_mps", "sway_scale_mps",
                  "yaw_rate_scale_radps", "integral_scale_ms", "speed_cmd_scale_mps", "turn_cmd_scale_radps",
                  "current_filter_s", "integral_limit_ms", "linear_radius_m", "integral_heading_rad",
                  "min_course_speed_mps")
        for name in scales:
            if not getattr(self, name) > 0:
                raise ValueError(f"TrackerConfig.{name} must be > 0, got {getattr(self, name)}")
        sp = np.asarray(self.speeds_mps, float)
        if sp.ndim != 1 or len(sp) < 2 or np.any(np.diff(sp) <= 0) or sp[0] <= 0:
            raise ValueError(f"TrackerConfig.speeds_mps must be >= 2 increasing positive speeds, got {self.speeds_mps}")
        if self.n_turn_nodes < 3 or self.n_turn_nodes % 2 == 0:
            raise ValueError(f"TrackerConfig.n_turn_nodes must be odd and >= 3 (a node at omega = 0), "
                             f"got {self.n_turn_nodes}")
        if not 0 < self.limit_fraction <= 1:
            raise ValueError(f"TrackerConfig.limit_fraction must be in (0, 1], got {self.limit_fraction}")

    @property
    def state_scales(self) -> np.ndarray:
        """(8,) Bryson scales of the error state, in ERROR_STATE_NAMES order."""
        return np.array([self.along_scale_m, self.cross_scale_m, self.heading_scale_rad, self.surge_scale_mps,
                         self.sway_scale_mps, self.yaw_rate_scale_radps, self.integral_scale_ms,
                         self.integral_scale_ms])

    @property
    def input_scales(self) -> np.ndarray:
        """(2,) Bryson scales of the command deviation (v_des m/s, w_des rad/s)."""
        return np.array([self.speed_cmd_scale_mps, self.turn_cmd_scale_radps])


# ------------------------------------------------------- steady circles
def equilibrium(speed_mps, turn_rate_radps, params: VehicleParams = REMUS100, iterations: int = 8):
    """Body velocities of the steady circle of water-relative speed V and turn rate omega.

    Arrays broadcast.  Returns (u*, v*, drift*) with u*^2 + v*^2 = V^2, the sway
    balance m11 u omega + (d_v + d_vv |v|) v = 0, and drift* = atan2(v*, u*)
    (course minus heading, rad).  The sway balance is solved in closed form
    for v given u and iterated with u = sqrt(V^2 - v^2): a contraction with
    factor about m11 |omega| / (2 d_vv u), below 0.5 for u >= 0.1 m/s, so 8
    iterations leave a relative error below 0.4 %, far less at speed.
    """
    V = np.asarray(speed_mps, float)
    w = np.asarray(turn_rate_radps, float)
    m11, d_v, d_vv = params.m11, params.d_v, params.d_vv
    V2 = V * V
    u = V * np.ones_like(w)
    v = np.zeros_like(u)
    for _ in range(iterations):
        g = m11 * u * w
        v = -np.sign(g) * (np.sqrt(d_v * d_v + 4.0 * d_vv * np.abs(g)) - d_v) / (2.0 * d_vv)
        u = np.sqrt(np.maximum(V2 - v * v, 0.0))
    return u, v, np.arctan2(v, u)


def equilibrium_thrust(u, v, turn_rate_radps, params: VehicleParams = REMUS100):
    """Surge force X (N) and yaw moment N (N m) the low-level controller applies on the circle."""
    p = params
    r = np.asarray(turn_rate_radps, float)
    X = (p.d_u + p.d_uu * np.abs(u)) * u - p.m22 * v * r
    N = (p.d_r + p.d_rr * np.abs(r)) * r - (p.m11 - p.m22) * u * v
    return X, N


def flyable(speed_mps, turn_rate_radps, params: VehicleParams = REMUS100, lowlevel: LowLevelParams = LowLevelParams(),
            v_max_mps: float = V_MAX_MPS, w_max_radps: float = W_MAX_RADPS, limit_fraction: float = 0.85):
    """Whether the steady circle (V, omega) can be flown with headroom for corrections.

    Flyable: the equilibrium thrust and moment within ``limit_fraction`` of the
    low-level limits, the turn-rate command within ``limit_fraction`` of w_max
    (the lateral loop corrects through w_des), and u* <= v_max.  The speed gets
    no headroom: the paper's action box tops out at the reference's top speed,
    and a vehicle at v_max cannot catch up from behind anyway.
    """
    u, v, _ = equilibrium(speed_mps, turn_rate_radps, params)
    X, N = equilibrium_thrust(u, v, turn_rate_radps, params)
    f = limit_fraction
    return ((u <= v_max_mps + 1e-12) & (np.abs(turn_rate_radps) <= f * w_max_radps + 1e-12)
            & (X <= f * lowlevel.x_max_n) & (X >= f * lowlevel.x_min_n) & (np.abs(N) <= f * lowlevel.n_max_nm))


def max_turn_rate(speed_mps: float, params: VehicleParams = REMUS100, lowlevel: LowLevelParams = LowLevelParams(),
                  v_max_mps: float = V_MAX_MPS, w_max_radps: float = W_MAX_RADPS,
                  limit_fraction: float = 0.85) -> float:
    """Largest flyable |omega| (rad/s) at water-relative speed V (bisection; flyability shrinks with |omega|)."""
    kw = dict(params=params, lowlevel=lowlevel, v_max_mps=v_max_mps, w_max_radps=w_max_radps,
              limit_fraction=limit_fraction)
    top = limit_fraction * w_max_radps
    if flyable(speed_mps, top, **kw):
        return float(top)
    if not flyable(speed_mps, 0.0, **kw):
        raise ValueError(f"no flyable circle at {speed_mps} m/s, not even a straight line")
    lo, hi = 0.0, float(top)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if flyable(speed_mps, mid, **kw) else (lo, mid)
    return lo


# ------------------------------------------------------ linear design
def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def error_model(speed_mps: float, turn_rate_radps: float, dmodel, params: VehicleParams = REMUS100):
    """Discrete error dynamics delta+ = A delta + B da at the circle (V, omega), zero current.

    dmodel: the discrete closed-loop model (:func:`fisher.dynamics.discretize.discretize`
    of :func:`closed_loop_model`).  Returns A (8, 8), B (8, 2) in the
    ERROR_STATE_NAMES coordinates; da = (v_des, w_des) minus the equilibrium command.
    """
    V, w, dt = float(speed_mps), float(turn_rate_radps), dmodel.dt_s
    u, v, drift = (float(q) for q in equilibrium(V, w, params))
    # Course 0 at step k: the world and course frames coincide, heading = -drift.
    x_eq = np.array([0.0, 0.0, -drift, u, v, w])
    Av, Bv = linearize(dmodel, x_eq, np.array([u, w]), (0.0, 0.0))
    # One step later the course frame has turned by omega dt: position errors and
    # the (world-accumulated) integral are seen rotated by -omega dt.
    Rn = _rot(-w * dt)
    A = np.zeros((NE, NE))
    B = np.zeros((NE, 2))
    A[:2, :6] = Rn @ Av[:2]
    A[2:6, :6] = Av[2:6]
    A[6:8, :2] = dt * Rn
    A[6:8, 6:8] = Rn
    B[:2] = Rn @ Bv[:2]
    B[2:6] = Bv[2:6]
    return A, B


@dataclass(frozen=True)
class GainSchedule:
    """LQR gains on a grid: K(V_i, s_j omega_max(V_i)) for s_j in [-1, 1].

    speeds_mps (nV,); turn_fractions (nS,); omega_max_radps (nV,) the largest
    flyable turn rate at each speed; gains (nV, nS, 2, 8); closed_loop_radius
    (nV, nS) the spectral radius of A - B K at each node.
    """

    speeds_mps: np.ndarray
    turn_fractions: np.ndarray
    omega_max_radps: np.ndarray
    gains: np.ndarray
    closed_loop_radius: np.ndarray

    def omega_max(self, speed_mps):
        """Largest flyable turn rate (rad/s) at speed(s) V, interpolated (clamped to the grid)."""
        return np.interp(speed_mps, self.speeds_mps, self.omega_max_radps)

    def gain(self, speed_mps, turn_rate_radps) -> np.ndarray:
        """Interpolated gains (M, 2, 8) at speeds (M,) and turn rates (M,).

        V is clamped to the grid and omega to +-omega_max(V): outside the
        flyable envelope the nearest flyable design is used.
        """
        sp = self.speeds_mps
        V = np.clip(np.atleast_1d(np.asarray(speed_mps, float)), sp[0], sp[-1])
        wm = self.omega_max(V)
        s = np.clip(np.atleast_1d(np.asarray(turn_rate_radps, float)) / wm, -1.0, 1.0)
        fi = np.interp(V, sp, np.arange(len(sp)))
        i0 = np.minimum(fi.astype(int), len(sp) - 2)
        fi -= i0
        nS = len(self.turn_fractions)
        fj = (s + 1.0) * 0.5 * (nS - 1)
        j0 = np.minimum(fj.astype(int), nS - 2)
        fj -= j0
        G = self.gains
        a, b = fi[:, None, None], fj[:, None, None]
        return ((1 - a) * (1 - b) * G[i0, j0] + a * (1 - b) * G[i0 + 1, j0]
                + (1 - a) * b * G[i0, j0 + 1] + a * b * G[i0 + 1, j0 + 1])


@functools.lru_cache(maxsize=8)
def design_schedule(config: TrackerConfig = TrackerConfig(), params: VehicleParams = REMUS100,
                    lowlevel: LowLevelParams = LowLevelParams(), dt_s: float = DT_S, integrator: str = "rk4",
                    v_max_mps: float = V_MAX_MPS, w_max_radps: float = W_MAX_RADPS) -> GainSchedule:
    """dlqr gains over the schedule grid of ``config`` (cached: the design takes a fraction of a second)."""
    dmodel = discretize(closed_loop_model(params, lowlevel), dt_s, integrator)
    Q = np.diag(config.state_scales ** -2.0)
    R = np.diag(config.input_scales ** -2.0)
    speeds = np.asarray(config.speeds_mps, float)
    fractions = np.linspace(-1.0, 1.0, config.n_turn_nodes)
    wmax = np.array([max_turn_rate(V, params, lowlevel, v_max_mps, w_max_radps, config.limit_fraction)
                     for V in speeds])
    gains = np.zeros((len(speeds), len(fractions), 2, NE))
    radius = np.zeros((len(speeds), len(fractions)))
    for i, V in enumerate(speeds):
        for j, s in enumerate(fractions):
            A, B = error_model(V, s * wmax[i], dmodel, params)
            K, _, E = control.dlqr(A, B, Q, R)
            gains[i, j] = K
            radius[i, j] = np.max(np.abs(E))
    for arr in (speeds, fractions, wmax, gains, radius):
        arr.setflags(write=False)
    return GainSchedule(speeds, fractions, wmax, gains, radius)


# ---------------------------------------------------------------- tracker
class WaypointTracker:
    """Gain-scheduled LQR waypoint tracker for N Fossen AUVs (see the module docstring).

    Stateful (current estimate, integral, last course): call :meth:`reset` at
    the start of each episode; :meth:`act` once per control step.
    """

    def __init__(self, config: TrackerConfig = TrackerConfig(), params: VehicleParams = REMUS100,
                 lowlevel: LowLevelParams = LowLevelParams(), dt_s: float = DT_S, integrator: str = "rk4",
                 v_max_mps: float = V_MAX_MPS, w_max_radps: float = W_MAX_RADPS, schedule: GainSchedule | None = None):
        self.config, self.params, self.lowlevel = config, params, lowlevel
        self.dt_s, self.integrator = float(dt_s), integrator
        self.v_max_mps, self.w_max_radps = float(v_max_mps), float(w_max_radps)
        # A schedule may be injected (tests use a deliberately wrong one).
        self.schedule = schedule if schedule is not None else design_schedule(
            config, params, lowlevel, self.dt_s, integrator, self.v_max_mps, self.w_max_radps)
        self._n = -1

    @classmethod
    def for_env(cls, env, config: TrackerConfig = TrackerConfig()) -> "WaypointTracker":
        """A tracker matched to a sim2 env's vehicle, low-level loop, dt, integrator and action box."""
        c, lim = env.config, env.config.limits
        return cls(config, c.vehicle, c.lowlevel, lim.dt_s, c.integrator, lim.v_max_mps, lim.w_max_radps)

    def reset(self, n_agents: int, heading_rad=None) -> None:
        """Clear the per-AUV memory; ``heading_rad`` (N,) seeds the course used while the reference is at rest."""
        n = int(n_agents)
        self._n = n
        self._course = np.zeros(n) if heading_rad is None else np.asarray(heading_rad, float).copy()
        self._integral = np.zeros((n, 2))
        self._current = np.zeros((n, 2))
        self._current_valid = False
        self._prev_v_ref = None
        self.last_error_state = np.zeros((n, NE))

    def equilibrium(self, speed_mps, turn_rate_radps):
        """(u*, v*, drift*) of the steady circle (V, omega): see :func:`equilibrium`."""
        return equilibrium(speed_mps, turn_rate_radps, self.params)

    def feedforward(self, u_eq, turn_rate_radps, speed_rate_mps2):
        """Equilibrium command plus surge-lag compensation: (N, 2) [u* + tau_u dV/dt, omega]."""
        return np.stack([u_eq + self.lowlevel.tau_u_s * speed_rate_mps2, turn_rate_radps], axis=1)

    def act(self, auv_state, auv_vel_xy, p_ref, v_ref, a_ref=None, lead_vel=None, lead_acc=None) -> np.ndarray:
        """Commands (N, 2) [v_des_mps, w_des_radps] inside the action box.

        auv_state (N, 6) [x, y, psi, u, v, r] (u, v through the water);
        auv_vel_xy (N, 2) velocity over ground; p_ref, v_ref, a_ref (N, 2) the
        reference position (m), velocity (m/s) and acceleration (m/s^2) in the
        world frame at this step.  Without a_ref it is the backward difference
        of successive v_ref.  lead_vel, lead_acc (N, 2), optional: the
        reference velocity and acceleration one yaw-loop time constant tau_r
        ahead; the turn-rate feed-forward then uses the turn rate there, since
        the first-order loop r' = (w_des - r) / tau_r follows omega(t) when
        w_des = omega + tau_r omega' ~ omega(t + tau_r).  The error state used
        is left in ``last_error_state`` (N, 8).
        """
        cfg, dt = self.config, self.dt_s
        s = np.asarray(auv_state, float)
        p_ref, v_ref = np.asarray(p_ref, float), np.asarray(v_ref, float)
        n = len(s)
        if n != self._n:
            self.reset(n, s[:, 2])
        if a_ref is None:
            a_ref = np.zeros_like(v_ref) if self._prev_v_ref is None else (v_ref - self._prev_v_ref) / dt
        a_ref = np.asarray(a_ref, float)
        self._prev_v_ref = v_ref.copy()
        psi, u, v, r = s[:, 2], s[:, 3], s[:, 4], s[:, 5]
        cp, sp = np.cos(psi), np.sin(psi)

        # Current: over-ground minus through-water velocity, low-pass filtered.
        if cfg.estimate_current:
            meas = np.asarray(auv_vel_xy, float) - np.stack([cp * u - sp * v, sp * u + cp * v], axis=1)
            if self._current_valid:
                self._current += (dt / (cfg.current_filter_s + dt)) * (meas - self._current)
            else:
                self._current, self._current_valid = meas.copy(), True

        # Water-relative reference: speed, course, turn rate, speed rate.
        w = v_ref - self._current
        V = np.hypot(w[:, 0], w[:, 1])
        moving = V > cfg.min_course_speed_mps
        self._course = np.where(moving, np.arctan2(w[:, 1], w[:, 0]), self._course)
        # Slower than the design grid through the water, the reference's course is
        # ill-conditioned (it swings with every change of the reference or of the
        # current estimate) and no heading holds it anyway: turn the error frame
        # towards the vehicle's own heading, fully at V = 0.  Position errors then
        # read ahead/abeam of the vehicle, and it turns to face a point it
        # cannot reach sideways before driving to it.
        blend = np.minimum(V / cfg.speeds_mps[0], 1.0)
        th = psi + blend * wrap_angle(self._course - psi)
        # Turn rate (w x a) / V^2 and speed rate (w . a) / V, with V held at the grid's
        # first speed or above: slower, a small acceleration would read as a wild turn.
        V2 = np.maximum(V, cfg.speeds_mps[0]) ** 2
        omega = np.clip((w[:, 0] * a_ref[:, 1] - w[:, 1] * a_ref[:, 0]) / V2, -self.w_max_radps, self.w_max_radps)
        vdot = np.where(moving, (w[:, 0] * a_ref[:, 0] + w[:, 1] * a_ref[:, 1]) / np.maximum(V, cfg.speeds_mps[0]),
                        0.0)

        # Error state in the course frame, relative to the steady circle.
        u_eq, v_eq, drift = self.equilibrium(V, omega)
        ct, st = np.cos(th), np.sin(th)
        d = s[:, :2] - p_ref
        dist = np.hypot(d[:, 0], d[:, 1])
        d = d * np.minimum(1.0, cfg.linear_radius_m / np.maximum(dist, 1e-12))[:, None]
        Z = self._integral
        delta = np.stack([ct * d[:, 0] + st * d[:, 1], -st * d[:, 0] + ct * d[:, 1],
                          wrap_angle(psi - th + drift), u - u_eq, v - v_eq, r - omega,
                          ct * Z[:, 0] + st * Z[:, 1], -st * Z[:, 0] + ct * Z[:, 1]], axis=1)
        self.last_error_state = delta

        K = self.schedule.gain(V, omega)
        omega_ff = omega
        if lead_vel is not None and lead_acc is not None:
            wl, al = np.asarray(lead_vel, float) - self._current, np.asarray(lead_acc, float)
            Vl2 = np.maximum(wl[:, 0] ** 2 + wl[:, 1] ** 2, cfg.speeds_mps[0] ** 2)  # as for omega
            omega_ff = np.clip((wl[:, 0] * al[:, 1] - wl[:, 1] * al[:, 0]) / Vl2, -self.w_max_radps,
                               self.w_max_radps)
        a = self.feedforward(u_eq, omega_ff, vdot) - np.einsum("nij,nj->ni", K, delta)
        # Facing away from the course, forward thrust only adds to the error (the
        # linear design cannot know): scale the speed by max(cos(heading error), 0)^2,
        # so a vehicle turned around turns in place first.  Second order in small
        # heading errors (1 - e^2), so the linear design is untouched.
        a[:, 0] *= np.maximum(np.cos(delta[:, 2]), 0.0) ** 2
        out = np.stack([np.clip(a[:, 0], 0.0, self.v_max_mps),
                        np.clip(a[:, 1], -self.w_max_radps, self.w_max_radps)], axis=1)

        # Anti-windup: integrate only inside the linear radius and heading window (the
        # integral is for small steady biases, not for gaps being closed), hold the
        # along-track part while the speed command is clipped and the cross-track part
        # while the turn command is, and bound it.
        near = (dist <= cfg.linear_radius_m) & (np.abs(delta[:, 2]) <= cfg.integral_heading_rad)
        dz_along = np.where(near & (out[:, 0] == a[:, 0]), dt * delta[:, 0], 0.0)
        dz_cross = np.where(near & (out[:, 1] == a[:, 1]), dt * delta[:, 1], 0.0)
        Z = Z + np.stack([ct * dz_along - st * dz_cross, st * dz_along + ct * dz_cross], axis=1)
        norm = np.hypot(Z[:, 0], Z[:, 1])
        self._integral = Z * np.minimum(1.0, cfg.integral_limit_ms / np.maximum(norm, 1e-12))[:, None]
        return out


# ----------------------------------------------------------- verification
@dataclass
class OperatingPointResult:
    """Verification of the tracker at one steady circle (V, omega).

    checked: False where the circle is not flyable with headroom (see
    :func:`flyable`; ``note`` says why), and then nothing else is filled in.
    spectral_radius of the discrete linear closed loop A - B K (K the gain the
    tracker schedules there), margin = 1 - spectral_radius; rel_error: the
    largest deviation of the nonlinear error trajectory from the linear
    prediction over the largest linear error (both in Bryson-scaled units).
    """

    speed_mps: float
    turn_rate_radps: float
    checked: bool
    note: str = ""
    spectral_radius: float = float("nan")
    margin: float = float("nan")
    rel_error: float = float("nan")
    stable: bool = False
    matches: bool = False

    @property
    def ok(self) -> bool:
        return (not self.checked) or (self.stable and self.matches)


@dataclass
class VerificationReport:
    """Per-operating-point results of :func:`verify_tracker`; ``ok`` when every checked point passes."""

    points: list[OperatingPointResult]
    rel_tol: float
    horizon_steps: int
    perturbation: tuple[float, float]  # (cross-track m, heading rad)
    ok: bool = field(init=False)

    def __post_init__(self):
        checked = [p for p in self.points if p.checked]
        self.ok = bool(checked) and all(p.ok for p in checked)

    @property
    def n_checked(self) -> int:
        return sum(p.checked for p in self.points)

    @property
    def min_margin(self) -> float:
        return min((p.margin for p in self.points if p.checked), default=float("nan"))

    @property
    def max_rel_error(self) -> float:
        return max((p.rel_error for p in self.points if p.checked), default=float("nan"))

    def summary(self) -> str:
        lines = [f"tracker verification: {'OK' if self.ok else 'FAILED'}; {self.n_checked}/{len(self.points)} "
                 f"points checked; min stability margin {self.min_margin:.4f}; max rel. error "
                 f"{self.max_rel_error:.4f} (tol {self.rel_tol}; perturbation {self.perturbation[0]} m, "
                 f"{self.perturbation[1]} rad)",
                 "   V m/s  omega rad/s   radius   margin  rel_err  ok"]
        for p in self.points:
            if p.checked:
                lines.append(f"  {p.speed_mps:6.2f}  {p.turn_rate_radps:+10.3f}  {p.spectral_radius:7.4f}  "
                             f"{p.margin:7.4f}  {p.rel_error:7.4f}  {'yes' if p.ok else 'NO'}")
            else:
                lines.append(f"  {p.speed_mps:6.2f}  {p.turn_rate_radps:+10.3f}  not checked: {p.note}")
        return "\n".join(lines)


def _circle(V, w, t):
    """Positions (M, 2) at time t (M,) on circles from the origin, course 0, speed V (M,), turn rate w (M,)."""
    x = w * t
    # sin(x)/x and (1 - cos x)/x, written with np.sinc so that omega = 0 is exact.
    return np.stack([V * t * np.sinc(x / np.pi), V * t * 0.5 * x * np.sinc(x / (2 * np.pi)) ** 2], axis=1)


def _why_not_flyable(V, w, tracker: WaypointTracker) -> str:
    f = tracker.config.limit_fraction
    if abs(w) > f * tracker.w_max_radps + 1e-12:
        return f"|omega| above {f:g} w_max: no turn-rate headroom for corrections"
    u, v, _ = equilibrium(V, w, tracker.params)
    if u > tracker.v_max_mps + 1e-12:
        return "surge above v_max"
    return f"equilibrium thrust/moment above {f:g} of the low-level limits"


@dataclass
class PerturbedResponses:
    """Linear vs nonlinear error responses of the tracker at steady circles.

    Row m is one circle flown from a perturbed start (see :func:`perturbed_responses`).
    speeds_mps (M,), turn_rates_radps (M,): the circles (water-relative speed,
    turn rate); side (M,): +1 or -1, the side of the path the start was
    perturbed to; t_s (H,) s; closed_loop (M, 8, 8): A - B K with K the gain
    the tracker schedules there; nonlinear (H, M, 8): the error state
    (ERROR_STATE_NAMES) of the Fossen model with the tracker in the loop;
    linear (H, M, 8): the prediction (A - B K)^k delta_0 from the same start;
    state_scales (8,): the Bryson scales that make the components comparable.
    """

    speeds_mps: np.ndarray
    turn_rates_radps: np.ndarray
    side: np.ndarray
    t_s: np.ndarray
    closed_loop: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    state_scales: np.ndarray

    def rel_error(self) -> np.ndarray:
        """(M,) max_k |S (delta_nl - delta_lin)| / max_k |S delta_lin|, S the inverse
        Bryson scales; inf where the nonlinear response blew up."""
        S = 1.0 / self.state_scales
        with np.errstate(all="ignore"):
            rel = (np.max(np.linalg.norm((self.nonlinear - self.linear) * S, axis=2), axis=0)
                   / np.max(np.linalg.norm(self.linear * S, axis=2), axis=0))
        return np.where(np.isfinite(rel), rel, np.inf)


def perturbed_responses(tracker: WaypointTracker, speeds_mps, turn_rates_radps, cross_track_m: float = 0.1,
                        heading_rad: float = 0.02, horizon_steps: int = 150,
                        both_sides: bool = True) -> PerturbedResponses:
    """Fly steady circles from a perturbed start, tracker in the loop, and predict the same with the linear design.

    speeds_mps, turn_rates_radps (M,): the circles (m/s, rad/s), meant to be
    flyable (:func:`flyable`): elsewhere the linear design does not hold.
    Each starts ``cross_track_m`` (m) off the path and ``heading_rad`` (rad)
    off the equilibrium heading, with the reference exactly on the circle
    (course 0 at t = 0, from the origin), zero current; with ``both_sides``
    each circle is flown a second time perturbed to the other side (rows M..2M-1
    of the result: towards the outside of a turn the correction asks for a
    tighter turn, which is where the headroom ends).  The nonlinear model is
    :func:`step_auvs` (the simulator's integrator, digital low-level loop and
    limits); all circles are simulated at once, one AUV each, for
    ``horizon_steps`` periods of the tracker's dt.
    """
    cfg, params = tracker.config, tracker.params
    Vc = np.atleast_1d(np.asarray(speeds_mps, float))
    Wc = np.atleast_1d(np.asarray(turn_rates_radps, float))
    if Vc.shape != Wc.shape or Vc.ndim != 1:
        raise ValueError(f"speeds_mps and turn_rates_radps must be (M,) arrays of one length; got {Vc.shape}, "
                         f"{Wc.shape}")
    dmodel = discretize(closed_loop_model(params, tracker.lowlevel), tracker.dt_s, tracker.integrator)
    K = tracker.schedule.gain(Vc, Wc)
    Acl = np.array([(lambda A, B: A - B @ K[m])(*error_model(Vc[m], Wc[m], dmodel, params))
                    for m in range(len(Vc))])
    reps = 2 if both_sides else 1
    M = len(Vc)
    Vb, Wb = np.tile(Vc, reps), np.tile(Wc, reps)
    sign = np.repeat([1.0, -1.0][:reps], M)
    Ab = np.concatenate([Acl] * reps)
    u, v, drift = equilibrium(Vb, Wb, params)
    state = np.stack([np.zeros_like(Vb), sign * cross_track_m, -drift + sign * heading_rad, u, v, Wb], axis=1)
    tracker.reset(reps * M, state[:, 2])
    dt = tracker.dt_s
    nl = np.zeros((horizon_steps, reps * M, NE))
    with np.errstate(all="ignore"):  # a deliberately bad tracker may blow up; that is a result
        for k in range(horizon_steps):
            t = np.full_like(Vb, k * dt)
            th = Wb * t
            p_ref = _circle(Vb, Wb, t)
            v_ref = Vb[:, None] * np.stack([np.cos(th), np.sin(th)], axis=1)
            a_ref = (Vb * Wb)[:, None] * np.stack([-np.sin(th), np.cos(th)], axis=1)
            c, s = np.cos(state[:, 2]), np.sin(state[:, 2])
            vel_xy = np.stack([c * state[:, 3] - s * state[:, 4], s * state[:, 3] + c * state[:, 4]], axis=1)
            act = tracker.act(state, vel_xy, p_ref, v_ref, a_ref)
            nl[k] = tracker.last_error_state
            state = step_auvs(state, act, (0.0, 0.0), dt, tracker.integrator, params, tracker.lowlevel)
        lin = np.zeros_like(nl)
        lin[0] = nl[0]
        for k in range(1, horizon_steps):
            lin[k] = np.einsum("mij,mj->mi", Ab, lin[k - 1])
    return PerturbedResponses(Vb, Wb, sign, np.arange(horizon_steps) * dt, Ab, nl, lin, cfg.state_scales)


def verify_tracker(tracker: WaypointTracker, speeds_mps=np.linspace(0.3, V_MAX_MPS, 8),
                   turn_rates_radps=np.linspace(-1.0, 1.0, 11), cross_track_m: float = 0.1,
                   heading_rad: float = 0.02, horizon_steps: int = 150, rel_tol: float = 0.3) -> VerificationReport:
    """Check the tracker on a grid of steady circles (V, omega), zero current.

    At each grid point flyable with headroom (:func:`flyable`; the others are
    reported, not checked):

    (a) the spectral radius of the discrete linear closed loop A - B K is
        below 1, with K the gain the tracker actually schedules there (so the
        interpolation between design nodes is verified too);
    (b) the nonlinear Fossen model (:func:`step_auvs`: the simulator's
        integrator, digital low-level loop and limits) with the same tracker
        in the loop, started ``cross_track_m`` off the path and ``heading_rad``
        off the equilibrium heading, follows the linear prediction
        delta_k = (A - B K)^k delta_0: max_k |S (delta_nl - delta_lin)| /
        max_k |S delta_lin| <= ``rel_tol`` over ``horizon_steps`` (S: the
        inverse Bryson scales, so metres, radians and m/s are comparable).

    The tolerance is loose-looking for a reason: on straight lines the sway
    damping d_v + d_vv |v| is linearised at v = 0, where the quadratic term has
    no slope, yet it dominates as soon as |v| > d_v / d_vv = 1.5 cm/s; the
    straight-line points deviate by about 20 % at 0.1 m / 0.02 rad and by 2 %
    at a tenth of that (the deviation scales with the perturbation: it is
    nonlinearity, not a model error).  In turns they deviate by < 10 %.
    All points are simulated at once, one AUV each (:func:`perturbed_responses`
    gives those responses themselves).
    """
    cfg, params = tracker.config, tracker.params
    VV, WW = np.meshgrid(np.asarray(speeds_mps, float), np.asarray(turn_rates_radps, float), indexing="ij")
    V, W = VV.ravel(), WW.ravel()
    fly = flyable(V, W, params, tracker.lowlevel, tracker.v_max_mps, tracker.w_max_radps, cfg.limit_fraction)
    results = [OperatingPointResult(float(a), float(b), bool(f), "" if f else _why_not_flyable(a, b, tracker))
               for a, b, f in zip(V, W, fly)]
    report = functools.partial(VerificationReport, results, rel_tol, horizon_steps, (cross_track_m, heading_rad))
    idx = np.flatnonzero(fly)
    if len(idx) == 0:
        return report()
    resp = perturbed_responses(tracker, V[idx], W[idx], cross_track_m, heading_rad, horizon_steps)
    M = len(idx)
    # (a) the linear closed loop at each point (the responses hold it once per side).
    radius = np.max(np.abs(np.linalg.eigvals(resp.closed_loop[:M])), axis=1)
    # (b) each point runs twice, perturbed to either side; the worse side counts.
    rel = resp.rel_error()
    rel = np.maximum(rel[:M], rel[M:])

    for m, i in enumerate(idx):
        r_ = results[i]
        r_.spectral_radius, r_.margin = float(radius[m]), float(1.0 - radius[m])
        r_.rel_error = float(rel[m])
        r_.stable = bool(radius[m] < 1.0)
        r_.matches = bool(rel[m] <= rel_tol)
    return report()


__all__ = ["ERROR_STATE_NAMES", "GainSchedule", "OperatingPointResult", "PerturbedResponses", "TrackerConfig",
           "VerificationReport", "WaypointTracker", "design_schedule", "equilibrium", "equilibrium_thrust",
           "error_model", "flyable", "max_turn_rate", "perturbed_responses", "verify_tracker", "wrap_angle"]
