"""A batch of B tracking episodes of N AUVs, stepped by one compiled call.

This is the engine behind every environment: the PettingZoo envs wrap a batch
of one, the learners step thousands.  Each episode owns its seed: the layout
(randomised scenario, current direction) comes from ``np.random.default_rng(seed)``
and the per-step noise from a counter-based hash of the seed, so an episode
evolves identically alone or in any batch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fisher.sim import kernel as K
from fisher.sim.config import EnvConfig
from fisher.sim.names import STATUS_NAMES, TERMINAL_REASONS, TRUNCATION_REASONS
from fisher.sim.noise import episode_key
from fisher.sim.scenarios import Scenario, get_scenario, sample_layout
from fisher.sim.sonar import detection_radius, thorp_alpha_db_per_km


# status code -> terminated / truncated (a table lookup: np.isin costs 13 us per call)
_IS_TERMINAL = np.array([name in TERMINAL_REASONS for name in STATUS_NAMES])
_IS_TRUNCATION = np.array([name in TRUNCATION_REASONS for name in STATUS_NAMES])

# Below this many episodes, thread start-up costs more than it saves (measured).
PARALLEL_MIN_BATCH = 256


@dataclass
class WorldState:
    """True world state of one episode (SI units), what experts and metrics use.

    auv_state (N, 6) [x_m, y_m, psi_rad, u_mps, v_mps, r_radps] with u, v
    body-frame velocity through the water; auv_vel_xy (N, 2) over-ground
    world-frame velocity; target_pos (2,), target_vel (2,); obstacles (M, 3)
    [cx_m, cy_m, radius_m]; current_xy (2,) m/s; time_s; step.
    """

    time_s: float
    step: int
    auv_state: np.ndarray
    auv_vel_xy: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray
    obstacles: np.ndarray
    current_xy: np.ndarray


# Autoreset gives row b the seeds s, s + B, s + 2B, ...: keep them all within int64.
MAX_SEED = 2 ** 62


def _check_seeds(seed, batch_size: int) -> np.ndarray:
    """(B,) int64 seeds from an int (row b gets seed + b) or B ints; each in [0, MAX_SEED)."""
    allowed = f"an integer in [0, 2**62), or a sequence of {batch_size} such integers"
    values = [seed] if np.ndim(seed) == 0 else list(np.asarray(seed, dtype=object).ravel())
    if np.ndim(seed) > 1 or any(isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer))
                                 or not 0 <= int(v) < MAX_SEED for v in values):
        raise ValueError(f"seed must be {allowed}; got {seed!r}")
    if np.ndim(seed) == 0:
        if int(seed) + batch_size > MAX_SEED:
            raise ValueError(f"seed must be {allowed} (and seed + {batch_size} < 2**62); got {seed!r}")
        return int(seed) + np.arange(batch_size, dtype=np.int64)
    if len(values) != batch_size:
        raise ValueError(f"seed must be {allowed}; got {len(values)} seeds")
    return np.array([int(v) for v in values], dtype=np.int64)


def _kernel_config(cfg: EnvConfig, n_agents: int) -> K.KernelConfig:
    s, r = cfg.sonar, cfg.reward
    a, b = r.ab
    mode = K.MODE_FOSSEN if cfg.sim == "sim2" else (
        K.MODE_VELOCITY if cfg.action_mode == "velocity" else K.MODE_UNICYCLE)
    phi, sig = cfg.effective_current.ar_coefficients(cfg.dt_s)
    noisy = cfg.noisy
    return K.KernelConfig(
        mode=mode, v_max=cfg.v_max_mps, w_max=cfg.w_max_radps, d_min=r.d_min_m, d_safe=r.d_safe_m,
        collision_m=cfg.auv_collision_distance_m, lambda0=r.lambda0_per_agent * n_agents,
        lambda_max=r.lambda_max_per_agent * n_agents, w1=r.w1, w2=r.w2, w3=r.w3_times_n / n_agents,
        ra=a, rb=b, r_c=detection_radius(s), lost_limit_steps=int(round(cfg.lost_time_s / cfg.dt_s)),
        n_obs=cfg.n_obstacles_observed, sl=s.source_level_db, ts=s.target_strength_db,
        di=s.directivity_index_db, dt_db=s.detection_threshold_db, nl=s.noise_level_db,
        alpha=thorp_alpha_db_per_km(s.frequency_khz),
        sigma_range=cfg.sigma_range_m if noisy else 0.0, sigma_bearing=cfg.sigma_bearing_rad if noisy else 0.0,
        sigma_vel=cfg.sigma_velocity_mps if noisy else 0.0, cur_phi=phi, cur_sig=sig)


class BatchEnv:
    """B episodes of one scenario with N AUVs.

    ``step(actions (B, N, 2))`` returns
    ``(obs (B, N, 4N+2N_o) float32, reward (B, N), terminated (B,), truncated (B,), info)``;
    ``reward``, ``terminated``, ``truncated`` and every entry of ``info`` but
    ``reset`` describe the transition just taken by each row.

    Episode ends.  Without autoreset a finished row is frozen: later steps
    leave it unchanged, return reward 0, ``info["stepped"]`` False and the
    same terminated/truncated flags, until :meth:`reset`.  With ``autoreset=True`` the batch uses Gymnasium's
    *same-step* autoreset: in the step where a row terminates or truncates,
    that row is reset at once with the next seed of its row (seed + B), its
    ``obs`` is the first observation of the new episode, ``info["reset"]`` is
    True for it, and ``info["final_obs"]`` holds the true last observation of
    the episode that ended.  ``info["final_obs"]`` is given on every step and
    for every row: the observation the transition led to (equal to ``obs``
    where no reset happened), so that
    ``(obs_t, actions_t, reward, info["final_obs"], terminated)`` is always one
    transition of one episode, and the action of a step is never applied to a
    row's new episode.

    ``info["applied_action"]`` (B, N, 2) is the action after clipping to the
    action box; ``info["status"]`` the kernel status code of each row after
    the transition (index into :data:`fisher.sim.names.STATUS_NAMES`: why the
    row ended, or 0 while running).
    """

    def __init__(self, scenario, n_agents: int, batch_size: int, config: EnvConfig = EnvConfig(),
                 autoreset: bool = False):
        if isinstance(n_agents, bool) or not isinstance(n_agents, (int, np.integer)) or n_agents < 2:
            raise ValueError(f"n_agents must be an integer >= 2, got {n_agents!r}")
        if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        self.scenario: Scenario = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
        self.n_agents, self.batch_size, self.config = int(n_agents), int(batch_size), config
        self.autoreset = autoreset
        self.obs_dim = config.obs_dim(self.n_agents)
        self.kcfg = _kernel_config(config, self.n_agents)
        self._step_kernel, self._sense_kernel = K.build_kernels(
            config.vehicle, config.lowlevel, float(config.dt_s), config.integrator,
            parallel=self.batch_size >= PARALLEL_MIN_BATCH)
        self.seeds = np.zeros(batch_size, dtype=np.int64)
        self._allocated_m = -1
        self.layouts = [None] * batch_size

    # ------------------------------------------------------------ reset
    def _allocate(self, m: int) -> None:
        B, N, P = self.batch_size, self.n_agents, self.config.n_path_points
        self.auv = np.zeros((B, N, 6))
        self.vel_xy = np.zeros((B, N, 2))
        self.cur = np.zeros((B, 2))
        self.cur_mean = np.zeros((B, 2))
        self.tgt_s = np.zeros(B)
        self.tgt_pos = np.zeros((B, 2))
        self.tgt_vel = np.zeros((B, 2))
        self.path = np.full((B, P, 2), np.nan)
        self.path_len = np.ones(B)
        self.speed = np.zeros(B)
        # Padding obstacles sit far away with zero radius: never seen, never near.
        self.obst = np.zeros((B, m, 3))
        self.obst[:, :, 0] = 1e9
        self.key = np.zeros(B, dtype=np.uint64)
        self.step_idx = np.zeros(B, dtype=np.int64)
        self.max_steps = np.zeros(B, dtype=np.int64)
        self.lost = np.zeros(B, dtype=np.int64)
        self.clip_count = np.zeros((B, N), dtype=np.int64)
        self.status = np.zeros(B, dtype=np.int8)
        self.lam = np.zeros(B)
        self.rew = np.zeros((B, N))
        self.terms = np.zeros((B, N, 4))
        self.meas = np.zeros((B, N, 3))
        self.obs = np.zeros((B, N, self.obs_dim), dtype=np.float32)
        self._allocated_m = m

    def _layout(self, rng: np.random.Generator):
        """The episode's layout: the first draw of its generator ``np.random.default_rng(seed)``."""
        cfg = self.config
        return sample_layout(self.scenario, self.n_agents, rng, randomize=cfg.randomize,
                             randomization=cfg.randomization, n_path_points=cfg.n_path_points, dt_s=cfg.dt_s)

    def _set_path(self, b: int, path_xy: np.ndarray) -> None:
        """Row b's target path; shorter paths are NaN-padded (the kernel finds their end), and a
        longer one than any so far widens the array for every row."""
        p = len(path_xy)
        if p > self.path.shape[1]:
            wider = np.full((self.batch_size, p, 2), np.nan)
            wider[:, :self.path.shape[1]] = self.path
            self.path = wider
        self.path[b] = np.nan
        self.path[b, :p] = path_xy

    def _reset_row(self, b: int, seed: int) -> None:
        cfg = self.config
        rng = np.random.default_rng(seed)
        lay = self._layout(rng)
        self.layouts[b] = lay
        self.seeds[b] = seed
        self.key[b] = episode_key(seed)
        self.auv[b] = 0.0
        self.auv[b, :, :2] = lay.auv_starts_xy
        self.auv[b, :, 2] = lay.start_heading_rad
        self.vel_xy[b] = 0.0
        self.cur_mean[b] = cfg.effective_current.mean_vector(rng)
        self.cur[b] = self.cur_mean[b]
        self.tgt_s[b] = 0.0
        self._set_path(b, lay.target_path_xy)
        self.path_len[b] = lay.path_length_m
        self.speed[b] = lay.target_speed_mps
        d0 = lay.target_path_xy[1] - lay.target_path_xy[0]
        self.tgt_pos[b] = lay.target_path_xy[0]
        self.tgt_vel[b] = lay.target_speed_mps * d0 / max(np.linalg.norm(d0), 1e-12)
        self.obst[b, :, :] = 0.0
        self.obst[b, :, 0] = 1e9
        m = len(lay.obstacles)
        self.obst[b, :m] = lay.obstacles
        self.step_idx[b] = 0
        self.max_steps[b] = int(np.ceil(lay.duration_s / cfg.dt_s - 1e-9))
        self.lost[b] = 0
        self.clip_count[b] = 0
        self.status[b] = K.STATUS_RUNNING

    def _obstacle_capacity(self, seeds) -> int:
        if self.scenario.generator is None:
            return max(len(self.scenario.obstacles), 1)
        return 8  # generated layouts (G1, G2) hold at most 4 obstacles; spare room for user generators

    def reset(self, seed=None):
        """Reset every episode.  ``seed``: int (row b gets seed + b), a sequence of B ints, or None.

        Returns (obs (B, N, D) float32, info).
        """
        B = self.batch_size
        if seed is None:
            seeds = np.random.SeedSequence().generate_state(B, dtype=np.uint32).astype(np.int64)
        else:
            seeds = _check_seeds(seed, B)
        m = self._obstacle_capacity(seeds)
        if m != self._allocated_m:
            self._allocate(m)
        for b in range(B):
            self._reset_row(b, int(seeds[b]))
        self._sense(np.ones(B, dtype=bool))
        return self.obs.copy(), self._info()

    def _sense(self, rows: np.ndarray) -> None:
        self._sense_kernel(self.kcfg, rows, self.auv, self.vel_xy, self.tgt_pos, self.tgt_vel, self.obst,
                           self.key, self.step_idx, self.obs, self.rew, self.terms, self.lam, self.meas)

    # ------------------------------------------------------------- step
    def step(self, actions):
        """Advance all running episodes by dt.  actions: (B, N, 2) float (see the class docstring)."""
        act = np.array(actions, dtype=np.float64)  # a copy: the kernel writes the clipped action into it
        if act.shape != (self.batch_size, self.n_agents, 2):
            raise ValueError(f"actions must have shape {(self.batch_size, self.n_agents, 2)}, got {act.shape}")
        if not np.isfinite(act).all():
            raise ValueError("actions must be finite (got NaN or inf); allowed: "
                             + self._action_range_text())
        active = self.status == K.STATUS_RUNNING
        self._step_kernel(self.kcfg, active, act, self.clip_count, self.auv, self.vel_xy, self.cur, self.cur_mean,
                          self.tgt_s, self.tgt_pos, self.tgt_vel, self.path, self.path_len, self.speed, self.obst,
                          self.key, self.step_idx, self.max_steps, self.lost, self.obs, self.rew, self.terms,
                          self.lam, self.meas, self.status)
        # A frozen row (no autoreset) keeps reporting how it ended.
        terminated = _IS_TERMINAL[self.status]
        truncated = _IS_TRUNCATION[self.status]
        rew = self.rew.copy()
        if not active.all():  # rows that did not step report reward 0 and action 0
            rew[~active] = 0.0
            act[~active] = 0.0
        info = self._info()
        info["stepped"] = active
        info["applied_action"] = act
        info["final_obs"] = obs = self.obs.copy()
        ended = (terminated | truncated) & active
        info["reset"] = ended & self.autoreset
        if self.autoreset and ended.any():
            for b in np.flatnonzero(ended):
                self._reset_row(b, int(self.seeds[b]) + self.batch_size)
            self._sense(ended)
            obs = self.obs.copy()
        return obs, rew, terminated, truncated, info

    def _action_range_text(self) -> str:
        c = self.config
        if c.sim == "sim1" and c.action_mode == "velocity":
            return f"world-frame velocity with norm <= {c.v_max_mps} m/s"
        return f"v_des in [0, {c.v_max_mps}] m/s, w_des in [-{c.w_max_radps}, {c.w_max_radps}] rad/s"

    def _info(self) -> dict:
        return {
            "status": self.status.copy(), "lambda": self.lam.copy(), "reward_terms": self.terms.copy(),
            "action_clip_count": self.clip_count.copy(), "step": self.step_idx.copy(),
            "target_measurement": self.meas.copy(),
        }

    # ------------------------------------------------------ checkpoints
    _STATE_KEYS = ("auv", "vel_xy", "cur", "cur_mean", "tgt_s", "tgt_pos", "tgt_vel", "path", "path_len", "speed",
                   "obst", "key", "step_idx", "max_steps", "lost", "clip_count", "status", "lam", "rew", "terms",
                   "meas", "obs", "seeds")

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Copies of every array that the next steps depend on (for a learner's checkpoint)."""
        if self._allocated_m < 0:
            raise RuntimeError("state_arrays() before reset()")
        return {k: getattr(self, k).copy() for k in self._STATE_KEYS}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore the batch from :meth:`state_arrays` of a batch of the same scenario, N, B and config."""
        m = arrays["obst"].shape[1] if arrays["obst"].ndim == 3 else -1
        if m < 1:
            raise ValueError("environment state: array 'obst' must have shape (B, M, 3)")
        self._allocate(m)
        self.path = np.full_like(np.asarray(arrays["path"], dtype=float), np.nan)  # its width follows the layouts
        for k in self._STATE_KEYS:
            want = getattr(self, k)
            got = np.asarray(arrays[k])
            if got.shape != want.shape or got.dtype != want.dtype:
                raise ValueError(f"environment state: array {k!r} is {got.dtype}{got.shape}, this batch needs "
                                 f"{want.dtype}{want.shape} (another scenario, N or batch size?)")
            setattr(self, k, got.copy())
        self.layouts = [self._layout(np.random.default_rng(int(sd))) for sd in self.seeds]

    # ----------------------------------------------------------- world
    def world(self, b: int = 0) -> WorldState:
        """A copy of the true world state of episode ``b``."""
        m = len(self.layouts[b].obstacles)
        return WorldState(time_s=float(self.step_idx[b] * self.config.dt_s), step=int(self.step_idx[b]),
                          auv_state=self.auv[b].copy(), auv_vel_xy=self.vel_xy[b].copy(),
                          target_pos=self.tgt_pos[b].copy(), target_vel=self.tgt_vel[b].copy(),
                          obstacles=self.obst[b, :m].copy(), current_xy=self.cur[b].copy())
