"""PettingZoo parallel environments for multi-AUV target tracking (sim1 and sim2).

Both are a :class:`~fisher.sim.batch.BatchEnv` of one episode behind the
``ParallelEnv`` API; the configuration decides whether the AUVs are particles
(sim1) or Fossen vehicles under current with sonar noise (sim2).
"""
from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from fisher.sim.estimation import EKFConfig, TargetEKF, target_features
from fisher.sim.batch import BatchEnv, WorldState
from fisher.sim.config import EnvConfig, config_with_overrides
from fisher.sim.names import STATUS_NAMES


class TrackingEnv(ParallelEnv):
    """N AUVs track a moving target among obstacles.

    Observation of AUV i (4N + 2 N_o, float32, in i's heading frame): target
    relative position and velocity, every other AUV's relative position and
    velocity (ascending index), then the N_o nearest detected obstacles as
    (EM cos theta, EM sin theta), EM the active echo margin in dB, 0 when fewer
    are detected.  Action: sim2 and sim1-"unicycle" [v_des_mps, w_des_radps] in
    [0, v_max] x [-w_max, w_max]; sim1-"velocity" a world-frame velocity (vx, vy)
    with norm <= v_max.  Out-of-range actions are clipped (counted in
    ``infos[a]["action_clip_count"]``), NaN raises.

    Episode end: a collision (an AUV on an obstacle surface or two AUVs within
    ``auv_collision_distance_m``) or losing the target (no AUV within the sonar
    detection radius for ``lost_time_s``) terminate; the scenario's time limit
    (the target reaching the end of its path) truncates.
    :attr:`termination_reason` names the end ("" while running).

    Infos hold only numbers and arrays, so that generic clients (TorchRL,
    BenchMARL) can build specs from them.  Each agent's info: ``absorbing``
    (terminated, not truncated: the transition into an absorbing state for
    DAC-style learners), ``status`` (the index of the end's name in
    :data:`fisher.sim.names.STATUS_NAMES`, 0 while running), ``step``,
    ``lambda``, ``reward_terms`` (4,) [r_tc, r_ti, r_o, r_l],
    ``action_clip_count``, ``applied_action`` (2,) (the action after
    clipping; zeros in the reset info) and ``target_measurement`` (3,).  The
    true world state that experts and metrics read is :meth:`world`.

    With ``config.target_source == "ekf"`` (sim2) the first four entries come
    from a :class:`~fisher.sim.estimation.TargetEKF` that fuses every detecting
    AUV's sonar fix, and each info holds ``target_estimate`` (4,)
    [x_m, y_m, vx_mps, vy_mps] and ``target_covariance`` (4, 4): NaN (and the
    raw fix left in the observation) until some AUV has detected the target.
    """

    metadata = {"name": "fisher_tracking_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, scenario, n_agents: int, config: EnvConfig = EnvConfig(), seed=None,
                 render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self._batch = BatchEnv(scenario, n_agents, 1, config)
        self.scenario = self._batch.scenario
        self.n_agents = self._batch.n_agents
        self.possible_agents = [f"auv_{i}" for i in range(self.n_agents)]
        self.agents: list[str] = []
        self._default_seed = seed
        self._episode = -1
        self._ekf: TargetEKF | None = None  # target_source="ekf": one filter per episode
        d = self._batch.obs_dim
        self._obs_space = spaces.Box(-np.inf, np.inf, (d,), np.float32)
        vm, wm = config.v_max_mps, config.w_max_radps
        if config.sim == "sim1" and config.action_mode == "velocity":
            self._act_box = (np.array([-vm, -vm], np.float32), np.array([vm, vm], np.float32))
        else:
            self._act_box = (np.array([0.0, -wm], np.float32), np.array([vm, wm], np.float32))

    # PettingZoo asks for the same space object on every call.
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Box(self._act_box[0], self._act_box[1], dtype=np.float32)

    @property
    def batch(self) -> BatchEnv:
        return self._batch

    def reset(self, seed=None, options=None):
        """Reset; with ``seed`` None the env's construction seed is used for the first
        episode and consecutive seeds after it (unseeded envs draw fresh entropy)."""
        self._episode += 1
        if seed is None and self._default_seed is not None:
            seed = int(self._default_seed) + self._episode
        obs, info = self._batch.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._ekf = TargetEKF(EKFConfig.from_env(self.config)) if self.config.target_source == "ekf" else None
        self._estimate_target(obs, info, first=True)
        return self._obs_dict(obs), self._info_dicts(info, False, False)

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if not isinstance(actions, dict) or set(actions) != set(self.possible_agents):
            got = sorted(map(str, actions)) if isinstance(actions, dict) else type(actions).__name__
            raise ValueError(f"actions must be a dict with one action per agent {self.possible_agents}; got {got}")
        try:
            act = np.array([np.asarray(actions[a], dtype=np.float64) for a in self.possible_agents])[None]
        except (TypeError, ValueError, OverflowError):
            act = None
        if act is None or act.shape != (1, self.n_agents, 2):
            raise ValueError(f"actions: each agent's action must be 2 numbers [v_des_mps, w_des_radps] "
                             f"(sim1 'velocity' mode: [vx_mps, vy_mps]); got {actions!r}")
        obs, rew, term, trunc, info = self._batch.step(act)
        self._estimate_target(obs, info, first=False)
        t, tr = bool(term[0]), bool(trunc[0])
        agents = self.possible_agents
        r = rew[0]
        rewards = {a: float(r[i]) for i, a in enumerate(agents)}
        terminations = {a: t for a in agents}
        truncations = {a: tr for a in agents}
        infos = self._info_dicts(info, t, tr)
        obs_d = self._obs_dict(obs)
        if t or tr:
            self.agents = []
        return obs_d, rewards, terminations, truncations, infos

    # --- target_source="ekf": the target entries of the observation come from the EKF ---
    def _estimate_target(self, obs, info, first: bool) -> None:
        """Feed this step's fixes to the EKF and write its estimate into ``obs`` (in place)."""
        if self._ekf is None:
            return
        w = self._batch.world(0)
        update = self._ekf.reset if first else self._ekf.step
        x, P = update(w.auv_state[:, :2], info["target_measurement"][0])
        if x is None:  # no AUV has detected the target yet
            x, P = np.full(4, np.nan), np.full((4, 4), np.nan)
        else:
            obs[0, :, :4] = target_features(x, w.auv_state, w.auv_vel_xy)
        info["target_estimate"], info["target_covariance"] = np.array(x, float), np.array(P, float)
    # --- end target_source ---

    def _obs_dict(self, obs):
        o = obs[0]
        return {a: o[i] for i, a in enumerate(self.possible_agents)}

    def _info_dicts(self, info, terminated: bool, truncated: bool):
        shared = {"absorbing": terminated and not truncated, "status": int(info["status"][0]),
                  "lambda": float(info["lambda"][0]), "step": int(info["step"][0])}
        terms, clips, meas = info["reward_terms"][0], info["action_clip_count"][0], info["target_measurement"][0]
        applied = info.get("applied_action", np.zeros((1, self.n_agents, 2)))[0]
        if self._ekf is not None:
            shared.update(target_estimate=info["target_estimate"], target_covariance=info["target_covariance"])
        return {a: dict(shared, reward_terms=terms[i], action_clip_count=int(clips[i]), target_measurement=meas[i],
                        applied_action=applied[i])
                for i, a in enumerate(self.possible_agents)}

    @property
    def episode_seed(self) -> int:
        """The seed of the running episode (its layout, current and noise)."""
        return int(self._started("episode_seed").seeds[0])

    @property
    def max_steps(self) -> int:
        """The running episode's time limit in steps (it depends on the layout)."""
        return int(self._started("max_steps").max_steps[0])

    @property
    def termination_reason(self) -> str:
        """Why the episode ended ("collision", "target_lost", "time_limit"), "" while running."""
        return STATUS_NAMES[int(self._started("termination_reason").status[0])]

    def _started(self, what: str):
        """The batch of the episode, or RuntimeError naming ``what`` before the first reset."""
        if not hasattr(self._batch, "status"):
            raise RuntimeError(f"TrackingEnv.{what}: no episode yet; call reset() first")
        return self._batch

    def world(self) -> WorldState:
        """The true world state now (a copy)."""
        return self._batch.world(0)

    @property
    def layout(self):
        """The geometry of the current episode (target path, obstacles, starts)."""
        return self._batch.layouts[0]

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from fisher.sim.render import render_world
        return render_world(self.world(), self.layout)

    def close(self):
        pass


def make_env(scenario, n_agents: int, sim: str = "sim2", seed=None, render_mode=None, **overrides) -> TrackingEnv:
    """Build a tracking environment.

    scenario: "1".."5", "G1", "G2", "2-cw", "2-ccw", an int, a Scenario, or the
    path of a scenario JSON file; n_agents: 2 or more; sim: "sim1" (particles)
    or "sim2" (Fossen AUVs, current, sonar noise); seed: the first episode's
    seed.  ``overrides`` are :class:`EnvConfig` fields (e.g. ``randomize=True``,
    ``integrator="euler"``) or ``reward_setting`` ("cooperative", "mixed", "split").
    """
    config = config_with_overrides(sim, overrides)
    return TrackingEnv(scenario, n_agents, config, seed=seed, render_mode=render_mode)
