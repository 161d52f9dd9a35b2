"""The paper's sim2sim tracking task as a Gymnasium env: one Fossen AUV follows a moving waypoint.

Section IV-A: "we train a one-by-one tracking RL policy, whose sole function
is to allow AUV to reach the specific waypoint with a specific velocity in the
simulated environment with disturbance (sim2)", rewarded by the negative
distance to the waypoint and the negative MSE of the velocity.  This module is
that task; :mod:`fisher.learn.rl_tracker` trains SAC on it and wraps the
result as a drop-in replacement of the LQR
:class:`~fisher.experts.tracker.WaypointTracker` inside
:class:`~fisher.experts.sim2sim.Sim2SimPolicy`.

Vehicle.  The sim2 AUV of the tracking env: the same Fossen model, digital
low-level surge/yaw-rate loop with its thrust limits and integrator
(:func:`fisher.dynamics.discretize.step_auvs`, the function the LQR tracker
is verified with, built from the same :func:`~fisher.dynamics.discretize.make_step`
as the simulator's kernel), the same action box [0, v_max] x [-w_max, w_max]
(clipped), and the ocean current of :class:`~fisher.dynamics.current.CurrentParams`
(mean plus first-order Gauss-Markov variation; here the mean speed is drawn
per episode from ``current_speed_range_mps`` so the policy sees weak and
strong currents).

Reference.  A waypoint moving like the particles of sim1 under the APF
expert (:func:`reference_path`): the velocity of a point integrated as in
sim1's "velocity" mode (p[k+1] = p[k] + dt v[k]) with a speed that moves
towards piecewise-constant targets in [0, v_max] under random acceleration
limits (stops included), and a course that turns at piecewise-constant rates
(switched abruptly, as the APF heading does, or ramped), bounded by
min(turn_fraction w_max, a_lat / V).  The tracker is told what :class:`Sim2SimPolicy`
tells it: at step k the position p[k], the central-difference velocity and
acceleration at k, and the same derivatives ``preview_steps`` later
(:func:`reference_derivatives`, the formulas of Sim2SimPolicy).

Observation (:func:`tracking_observation`, 19 float32, vectors in the AUV's
heading frame): reference position minus own position (m, its norm clipped
to ``obs_clip_m``), the same clipped to 0.5 m (a fine-scale copy: the
observation scaler, fitted on wide warm-up data, would otherwise squeeze
the centimetres that the tracking accuracy is about), reference velocity (m/s) and acceleration (m/s^2), the
same two ``preview_steps`` ahead, own body velocities through the water
u, v (m/s) and r (rad/s), own velocity over ground (m/s; minus (u, v) it is
the current), and the reference's turn rate now and ahead (rad/s, the cross
product of velocity and acceleration over speed^2, speed floored at
0.3 m/s, clipped to +-w_max).

Reward after each step k -> k+1: r = -(w_d |p - p_r[k+1]| + w_v mean((v_xy -
v_r[k+1])^2)), distance in m and velocity MSE over the two world components
in (m/s)^2 (defaults w_d = w_v = 1, the paper's plain sum).

Episode: ``episode_steps`` control steps, then truncation; also truncated
(not terminated: the task has no terminal state, so learners bootstrap) when
the AUV is more than ``max_distance_m`` from the waypoint.  Nothing
terminates.

:class:`WaypointBatch` runs E such episodes at once (numpy over the batch,
one ``step_auvs`` call per step); :class:`WaypointEnv` is one of them behind
the Gymnasium API.  Everything random in an episode (reference, start,
current) comes from ``np.random.default_rng(episode_seed)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fisher.dynamics.angles import wrap_angle
from fisher.dynamics.current import CurrentParams
from fisher.dynamics.discretize import step_auvs
from fisher.sim.config import EnvConfig

OBS_DIM = 19
OBS_NAMES = ("e_x_m", "e_y_m", "ef_x_m", "ef_y_m", "vr_x_mps", "vr_y_mps", "ar_x_mps2", "ar_y_mps2", "vl_x_mps",
             "vl_y_mps", "al_x_mps2", "al_y_mps2", "u_mps", "v_mps", "r_radps", "vg_x_mps", "vg_y_mps", "omega_r_radps",
             "omega_l_radps")
TURN_SPEED_FLOOR_MPS = 0.3  # below it a small acceleration would read as a wild turn rate
FINE_CLIP_M = 0.5  # the fine-scale copy of the position error


@dataclass(frozen=True)
class WaypointConfig:
    """The waypoint-tracking task: episode, reward, start and reference distributions (SI units).

    preview_steps: how far ahead the "lead" derivatives are (None: round(tau_r / dt),
    Sim2SimPolicy's preview, 4 at 12.5 Hz).  start_on_reference_p: probability that
    an episode starts as sim2sim does (AUV at rest on the waypoint, which is at rest;
    heading along its first course, or within about 0.5 rad of it); otherwise the AUV
    starts up to ``start_offset_m`` away, with a random heading and surge speed.
    segment_s: duration range of a piece of the reference's speed/turn profile;
    accel_mps2: range of its speed-change limit; lateral_accel_mps2: range of the
    bound a_lat on V omega; straight_p, stop_p, abrupt_turn_p: probabilities that a
    piece flies straight, comes to rest, switches its turn rate in one step;
    cruise_p: probability that a moving piece's target speed is drawn from the normal
    ``cruise_mps`` (mean, std), as the APF expert cruises at the target's speed (the
    rest are uniform in [0, v_max]); speed_range_mps: the range the pieces' target
    speeds are clipped to (None: [0, v_max]); turn_fraction: the turn-rate bound as a
    fraction of w_max (the yaw loop needs headroom to correct).  The defaults keep the
    references mostly flyable (the LQR tracker follows them to about 0.2 m RMS, most
    of it in stops and sharp turns at low speed) while still covering those and runs
    at v_max.
    """

    episode_steps: int = 500
    preview_steps: int | None = None
    distance_weight: float = 1.0
    velocity_weight: float = 1.0
    max_distance_m: float = 10.0
    obs_clip_m: float = 5.0
    start_on_reference_p: float = 0.5
    start_offset_m: float = 3.0
    current_speed_range_mps: tuple[float, float] = (0.0, 0.3)
    segment_s: tuple[float, float] = (2.0, 10.0)
    accel_mps2: tuple[float, float] = (0.05, 0.8)
    lateral_accel_mps2: tuple[float, float] = (0.05, 0.6)
    straight_p: float = 0.5
    stop_p: float = 0.05
    abrupt_turn_p: float = 0.3
    cruise_p: float = 0.7
    cruise_mps: tuple[float, float] = (1.2, 0.2)
    turn_fraction: float = 0.7
    speed_range_mps: tuple[float, float] | None = None

    def __post_init__(self):
        if isinstance(self.episode_steps, bool) or not isinstance(self.episode_steps, int) or self.episode_steps < 2:
            raise ValueError(f"WaypointConfig.episode_steps must be an integer >= 2, got {self.episode_steps!r}")
        if self.preview_steps is not None and (not isinstance(self.preview_steps, int) or self.preview_steps < 0):
            raise ValueError(f"WaypointConfig.preview_steps must be None or an integer >= 0, "
                             f"got {self.preview_steps!r}")
        for name in ("distance_weight", "velocity_weight"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"WaypointConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("max_distance_m", "obs_clip_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"WaypointConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("start_on_reference_p", "straight_p", "stop_p", "abrupt_turn_p", "cruise_p", "turn_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"WaypointConfig.{name} must be a probability in [0, 1], got {getattr(self, name)!r}")
        if not self.start_offset_m >= 0:
            raise ValueError(f"WaypointConfig.start_offset_m must be >= 0, got {self.start_offset_m!r}")
        for name, lo in (("current_speed_range_mps", 0.0), ("segment_s", 1e-9), ("accel_mps2", 1e-9),
                         ("lateral_accel_mps2", 1e-9)):
            a, b = getattr(self, name)
            if not lo <= a <= b:
                raise ValueError(f"WaypointConfig.{name} must be a range (low, high) with {lo:g} <= low <= high, "
                                 f"got {(a, b)!r}")
        if self.speed_range_mps is not None and not 0.0 <= self.speed_range_mps[0] <= self.speed_range_mps[1]:
            raise ValueError(f"WaypointConfig.speed_range_mps must be None or (low, high) with 0 <= low <= high, "
                             f"got {self.speed_range_mps!r}")
        if self.current_speed_range_mps[1] > 1.5:
            raise ValueError("WaypointConfig.current_speed_range_mps: at most 1.5 m/s (CurrentParams' bound)")

    def preview(self, env_config: EnvConfig) -> int:
        """The preview in steps for this vehicle and period."""
        if self.preview_steps is not None:
            return self.preview_steps
        return int(round(env_config.lowlevel.tau_r_s / env_config.dt_s))


# ------------------------------------------------------------ reference
def reference_path(rng: np.random.Generator, n_points: int, dt_s: float, v_max_mps: float, w_max_radps: float,
                   config: WaypointConfig = WaypointConfig(), start_xy=(0.0, 0.0), course_rad: float = 0.0,
                   speed_mps: float = 0.0) -> np.ndarray:
    """Positions (n_points, 2) m of a waypoint sampled every ``dt_s`` s (see the module docstring).

    Starts at ``start_xy`` moving at ``speed_mps`` along ``course_rad``.  Speeds stay
    in [0, v_max_mps], turn rates within +-turn_fraction w_max_radps and +-a_lat / V.
    """
    cfg = config
    speeds = (0.0, v_max_mps) if cfg.speed_range_mps is None else cfg.speed_range_mps
    p = np.empty((n_points, 2))
    p[0] = start_xy
    V, th, w = float(speed_mps), float(course_rad), 0.0
    k = 0
    while k < n_points - 1:
        n_seg = max(1, int(round(rng.uniform(*cfg.segment_s) / dt_s)))
        if rng.random() < cfg.stop_p:
            V_goal = 0.0
        else:
            if rng.random() < cfg.cruise_p:  # around the target's cruise speed, where the APF expert spends its time
                V_goal = float(np.clip(rng.normal(*cfg.cruise_mps), 0.0, v_max_mps))
            else:
                V_goal = rng.uniform(0.0, v_max_mps)
            V_goal = float(np.clip(V_goal, *speeds))
        dv = rng.uniform(*cfg.accel_mps2) * dt_s
        a_lat = rng.uniform(*cfg.lateral_accel_mps2)
        w_goal = 0.0 if rng.random() < cfg.straight_p else rng.uniform(-1.0, 1.0)  # fraction of the bound
        abrupt = rng.random() < cfg.abrupt_turn_p
        dw = rng.uniform(0.5, 3.0) * dt_s  # turn-rate ramp, rad/s per step
        for _ in range(min(n_seg, n_points - 1 - k)):
            V = V + float(np.clip(V_goal - V, -dv, dv))
            bound = min(cfg.turn_fraction * w_max_radps, a_lat / max(V, 1e-6))
            target = w_goal * bound
            w = target if abrupt else w + float(np.clip(target - w, -dw, dw))
            w = float(np.clip(w, -bound, bound))
            th += w * dt_s
            p[k + 1] = p[k] + dt_s * V * np.array([math.cos(th), math.sin(th)])
            k += 1
    return p


def reference_derivatives(refs: np.ndarray, k, dt_s: float):
    """Central-difference velocity (m/s) and acceleration (m/s^2) of sampled positions at step k.

    refs (..., P, 2) (P along axis -2), k an int or an (E,) array of steps (one per
    leading row); before the start the point is at rest (refs[-1] = refs[0]), as in
    :class:`~fisher.experts.sim2sim.Sim2SimPolicy`.  Returns two (..., 2) arrays.
    """
    refs = np.asarray(refs, float)
    k = np.asarray(k)
    km = np.maximum(k - 1, 0)
    if refs.ndim == 2:
        p_prev, p_now, p_next = refs[km], refs[k], refs[k + 1]
    else:
        rows = np.arange(len(refs))
        p_prev, p_now, p_next = refs[rows, km], refs[rows, k], refs[rows, k + 1]
    return (p_next - p_prev) / (2.0 * dt_s), (p_next - 2.0 * p_now + p_prev) / (dt_s * dt_s)


# ------------------------------------------------------------ observation
def _body(c, s, vec):
    """World vectors (E, 2) into heading frames given cos, sin of the heading (E,)."""
    return np.stack([c * vec[:, 0] + s * vec[:, 1], -s * vec[:, 0] + c * vec[:, 1]], axis=1)


def _turn_rate(v, a, w_max):
    V2 = np.maximum(v[:, 0] ** 2 + v[:, 1] ** 2, TURN_SPEED_FLOOR_MPS ** 2)
    return np.clip((v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / V2, -w_max, w_max)


def tracking_observation(auv_state, auv_vel_xy, p_ref, v_ref, a_ref, v_lead, a_lead, clip_m: float,
                         w_max_radps: float) -> np.ndarray:
    """The tracker's observation (E, 19) float32 (see the module docstring and :data:`OBS_NAMES`).

    auv_state (E, 6) [x, y, psi, u, v, r]; auv_vel_xy (E, 2) over ground; p_ref, v_ref,
    a_ref, v_lead, a_lead (E, 2) world frame, SI units.
    """
    s = np.asarray(auv_state, float)
    c, sn = np.cos(s[:, 2]), np.sin(s[:, 2])
    e = np.asarray(p_ref, float) - s[:, :2]
    norm = np.hypot(e[:, 0], e[:, 1])
    fine = e * np.minimum(1.0, FINE_CLIP_M / np.maximum(norm, 1e-12))[:, None]
    e = e * np.minimum(1.0, clip_m / np.maximum(norm, 1e-12))[:, None]
    v_ref, a_ref = np.asarray(v_ref, float), np.asarray(a_ref, float)
    v_lead, a_lead = np.asarray(v_lead, float), np.asarray(a_lead, float)
    obs = np.concatenate([_body(c, sn, e), _body(c, sn, fine), _body(c, sn, v_ref), _body(c, sn, a_ref),
                          _body(c, sn, v_lead), _body(c, sn, a_lead), s[:, 3:6],
                          _body(c, sn, np.asarray(auv_vel_xy, float)), _turn_rate(v_ref, a_ref, w_max_radps)[:, None],
                          _turn_rate(v_lead, a_lead, w_max_radps)[:, None]], axis=1)
    return obs.astype(np.float32)


def tracking_reward(auv_xy, auv_vel_xy, p_ref, v_ref, distance_weight: float = 1.0,
                    velocity_weight: float = 1.0) -> np.ndarray:
    """-(w_d |p - p_r| + w_v mean_xy((v - v_r)^2)) per row: (E,) from (E, 2) arrays (m, m/s)."""
    d = np.hypot(*(np.asarray(auv_xy, float) - np.asarray(p_ref, float)).T)
    mse = np.mean((np.asarray(auv_vel_xy, float) - np.asarray(v_ref, float)) ** 2, axis=-1)
    return -(distance_weight * d + velocity_weight * mse)


# ------------------------------------------------------------ batch
@dataclass
class _Episode:
    refs: np.ndarray  # (P, 2) waypoint positions, P = episode_steps + preview + 2
    currents: np.ndarray  # (episode_steps + 1, 2) current at each step, m/s
    start: np.ndarray  # (6,) initial AUV state


def sample_episode(seed: int, config: WaypointConfig, env_config: EnvConfig) -> _Episode:
    """Reference, current and start of one episode, all from ``np.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    cfg, ec = config, env_config
    dt, T, L = ec.dt_s, cfg.episode_steps, cfg.preview(ec)
    course = rng.uniform(-math.pi, math.pi)
    on_ref = rng.random() < cfg.start_on_reference_p
    speed0 = 0.0 if on_ref else rng.uniform(0.0, ec.v_max_mps)
    refs = reference_path(rng, T + L + 2, dt, ec.v_max_mps, ec.w_max_radps, cfg, (0.0, 0.0), course, speed0)
    start = np.zeros(6)
    if on_ref:  # at the waypoint, at rest, facing along its first course or near it
        start[2] = wrap_angle(course + (rng.normal(0.0, 0.5) if rng.random() < 0.5 else 0.0))
    else:
        r, ang = cfg.start_offset_m * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        start[:2] = r * math.cos(ang), r * math.sin(ang)
        start[2] = wrap_angle(course + rng.normal(0.0, 0.5) if rng.random() < 0.5 else rng.uniform(-math.pi, math.pi))
        start[3] = rng.uniform(0.0, ec.v_max_mps)
    # Current: the env's process with a mean speed drawn per episode.
    cp = ec.current
    lo, hi = cfg.current_speed_range_mps
    mean = CurrentParams(rng.uniform(lo, hi), cp.direction_rad, cp.sigma_mps, cp.time_constant_s)
    phi, sig = mean.ar_coefficients(dt)
    c_mean = mean.mean_vector(rng)
    cur = np.empty((T + 1, 2))
    cur[0] = c_mean
    noise = rng.standard_normal((T, 2))
    for k in range(T):
        cur[k + 1] = c_mean + phi * (cur[k] - c_mean) + sig * noise[k]
    return _Episode(refs, cur, start)


class WaypointBatch:
    """E waypoint-tracking episodes stepped together (numpy over the batch).

    Arrays: ``auv_state`` (E, 6) [x, y, psi, u, v, r], ``auv_vel_xy`` (E, 2) over
    ground, ``step`` (E,) int, ``refs`` (E, P, 2), ``currents`` (E, T + 1, 2).
    Rows are reset individually (:meth:`reset_rows`); a finished row keeps its
    last state until then.
    """

    def __init__(self, n_envs: int, config: WaypointConfig = WaypointConfig(),
                 env_config: EnvConfig = EnvConfig()):
        if env_config.sim != "sim2":
            raise ValueError(f"the waypoint task flies sim2's Fossen AUVs; got an env config of {env_config.sim}")
        self.config, self.env_config, self.n_envs = config, env_config, int(n_envs)
        self.preview_steps = config.preview(env_config)
        E, T, P = self.n_envs, config.episode_steps, config.episode_steps + self.preview_steps + 2
        self.auv_state = np.zeros((E, 6))
        self.auv_vel_xy = np.zeros((E, 2))
        self.step_idx = np.zeros(E, dtype=np.int64)
        self.refs = np.zeros((E, P, 2))
        self.currents = np.zeros((E, T + 1, 2))
        self.seeds = np.zeros(E, dtype=np.int64)
        lim = env_config.limits
        self.action_low = np.array([0.0, -lim.w_max_radps])
        self.action_high = np.array([lim.v_max_mps, lim.w_max_radps])

    _STATE = ("auv_state", "auv_vel_xy", "step_idx", "refs", "currents", "seeds")

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything the next steps depend on (for training checkpoints)."""
        return {k: getattr(self, k).copy() for k in self._STATE}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        for k in self._STATE:
            have = getattr(self, k)
            if arrays[k].shape != have.shape:
                raise ValueError(f"waypoint batch state {k!r}: shape {arrays[k].shape}, expected {have.shape} "
                                 f"(another n_envs, episode length or preview?)")
            setattr(self, k, np.array(arrays[k], dtype=have.dtype))

    def reset_rows(self, rows, seeds) -> None:
        """Start new episodes in ``rows`` with episode seeds ``seeds`` (one int each)."""
        for b, seed in zip(np.atleast_1d(rows), np.atleast_1d(seeds)):
            ep = sample_episode(int(seed), self.config, self.env_config)
            self.refs[b], self.currents[b] = ep.refs, ep.currents
            self.auv_state[b] = ep.start
            c, s = math.cos(ep.start[2]), math.sin(ep.start[2])
            self.auv_vel_xy[b] = (c * ep.start[3] + ep.currents[0, 0], s * ep.start[3] + ep.currents[0, 1])
            self.step_idx[b] = 0
            self.seeds[b] = int(seed)

    def reference(self, k=None):
        """(p_ref, v_ref, a_ref, v_lead, a_lead), each (E, 2), at steps k (default: each row's step)."""
        k = self.step_idx if k is None else np.asarray(k)
        rows = np.arange(self.n_envs)
        dt = self.env_config.dt_s
        v, a = reference_derivatives(self.refs, k, dt)
        vl, al = reference_derivatives(self.refs, k + self.preview_steps, dt)
        return self.refs[rows, k], v, a, vl, al

    def observe(self) -> np.ndarray:
        """Observations (E, 19) float32 of every row at its current step."""
        return tracking_observation(self.auv_state, self.auv_vel_xy, *self.reference(), self.config.obs_clip_m,
                                    self.env_config.w_max_radps)

    def distance(self) -> np.ndarray:
        """(E,) m from each AUV to its waypoint at the current step."""
        p = self.refs[np.arange(self.n_envs), self.step_idx]
        return np.hypot(*(self.auv_state[:, :2] - p).T)

    def step(self, actions):
        """Advance every row by dt with actions (E, 2) [v_des_mps, w_des_radps] (clipped to the box).

        Returns (obs (E, 19) float32, reward (E,), truncated (E,) bool, info) with info
        ``applied_action`` (E, 2), ``distance_m`` (E,) and ``velocity_mse`` (E,) after
        the step.  Rows past their last step must be reset first.
        """
        act = np.asarray(actions, dtype=float)
        if act.shape != (self.n_envs, 2):
            raise ValueError(f"actions must have shape {(self.n_envs, 2)} [v_des_mps, w_des_radps], got {act.shape}")
        if not np.isfinite(act).all():
            raise ValueError("actions must be finite (got NaN or inf)")
        T = self.config.episode_steps
        if (self.step_idx >= T).any():
            raise RuntimeError("step() on a finished episode row; reset it first")
        act = np.clip(act, self.action_low, self.action_high)
        ec, rows = self.env_config, np.arange(self.n_envs)
        cur = self.currents[rows, self.step_idx]
        s = step_auvs(self.auv_state, act, cur, ec.dt_s, ec.integrator, ec.vehicle, ec.lowlevel)
        if not np.isfinite(s).all():  # cannot happen for a dt that EnvConfig accepts; say so if it does
            raise FloatingPointError("the Fossen step diverged; the dt is outside the integrator's stable range")
        s[:, 2] = wrap_angle(s[:, 2])
        c, sn = np.cos(s[:, 2]), np.sin(s[:, 2])
        self.auv_state = s
        self.auv_vel_xy = np.stack([c * s[:, 3] - sn * s[:, 4], sn * s[:, 3] + c * s[:, 4]], axis=1) + cur
        self.step_idx = self.step_idx + 1
        p_ref, v_ref, *_ = self.reference()
        cfg = self.config
        reward = tracking_reward(s[:, :2], self.auv_vel_xy, p_ref, v_ref, cfg.distance_weight, cfg.velocity_weight)
        dist = np.hypot(*(s[:, :2] - p_ref).T)
        mse = np.mean((self.auv_vel_xy - v_ref) ** 2, axis=1)
        truncated = (self.step_idx >= T) | (dist > cfg.max_distance_m)
        return self.observe(), reward, truncated, {"applied_action": act, "distance_m": dist, "velocity_mse": mse}


# ------------------------------------------------------------ gymnasium
class WaypointEnv(gym.Env):
    """One AUV of sim2 follows a moving waypoint (see the module docstring): Gymnasium API.

    ``reset(seed=...)`` seeds the env's generator, from which each episode's seed is
    drawn, so a seeded reset and the same actions give the same episode.
    Action Box [0, v_max] x [-w_max, w_max] float32 ([v_des_mps, w_des_radps]);
    observation Box (19,) float32.  Info: ``distance_m``, ``velocity_mse``,
    ``episode_seed``, ``step`` (and after a step ``applied_action``).
    """

    metadata = {"render_modes": []}

    def __init__(self, config: WaypointConfig = WaypointConfig(), env_config: EnvConfig = EnvConfig()):
        self.config, self.env_config = config, env_config
        self._batch = WaypointBatch(1, config, env_config)
        lim = env_config.limits
        self.action_space = spaces.Box(np.array([0.0, -lim.w_max_radps], np.float32),
                                       np.array([lim.v_max_mps, lim.w_max_radps], np.float32), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        self._running = False

    @classmethod
    def for_env(cls, env, config: WaypointConfig = WaypointConfig()) -> "WaypointEnv":
        """The waypoint task on the vehicle, low-level loop, current, dt and action box of a sim2 tracking env."""
        return cls(config, env.config)

    @property
    def batch(self) -> WaypointBatch:
        return self._batch

    @property
    def max_steps(self) -> int:
        return self.config.episode_steps

    def _info(self) -> dict:
        b = self._batch
        return {"distance_m": float(b.distance()[0]), "episode_seed": int(b.seeds[0]), "step": int(b.step_idx[0])}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._batch.reset_rows([0], [int(self.np_random.integers(0, 2 ** 31 - 1))])
        self._running = True
        return self._batch.observe()[0], dict(self._info(), velocity_mse=0.0)

    def step(self, action):
        if not self._running:
            raise RuntimeError("step() on a finished episode; call reset() first")
        obs, rew, trunc, info = self._batch.step(np.asarray(action, dtype=float).reshape(1, 2))
        self._running = not bool(trunc[0])
        out = dict(self._info(), velocity_mse=float(info["velocity_mse"][0]),
                   applied_action=info["applied_action"][0].astype(np.float32))
        return obs[0], float(rew[0]), False, bool(trunc[0]), out


__all__ = ["OBS_DIM", "OBS_NAMES", "WaypointBatch", "WaypointConfig", "WaypointEnv", "reference_derivatives",
           "reference_path", "sample_episode", "tracking_observation", "tracking_reward"]
