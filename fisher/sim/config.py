"""Typed configuration of the tracking environments, with the paper's defaults."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from fisher.dynamics.current import NO_CURRENT, CurrentParams
from fisher.dynamics.discretize import INTEGRATORS
from fisher.dynamics.params import LowLevelParams, VehicleParams
from fisher.sim import table1
from fisher.sim.names import SIMS
from fisher.sim.reward import RewardConfig
from fisher.sim.scenarios import RandomizationConfig
from fisher.sim.sonar import SonarParams

ACTION_MODES = ("velocity", "unicycle")
TARGET_SOURCES = ("true", "ekf")  # where the target entries of the observation come from


@dataclass(frozen=True)
class ActionLimits:
    """What a controller may command: v_des in [0, v_max_mps], |w_des| <= w_max_radps
    (sim1 "velocity" mode: a world-frame velocity of norm <= v_max_mps), once every dt_s."""

    v_max_mps: float
    w_max_radps: float
    dt_s: float


@dataclass(frozen=True)
class EnvConfig:
    """One tracking environment.  Defaults: Table I of the paper and SPEC.md.

    sim1 models AUVs as particles without actuator or environment effects;
    ``action_mode`` "velocity" takes a world-frame velocity vector (|v| <= v_max,
    longer vectors are scaled down), "unicycle" the sim2 command
    (v_des, w_des).  sim2 always takes (v_des, w_des), tracked by the low-level
    controller of a Fossen AUV under current, and adds sonar noise.
    ``target_source`` "true" gives each AUV its own sonar fix of the target
    (exact in sim1, noisy in sim2); "ekf" (sim2 only) replaces it by the
    estimate of a filter fusing all AUVs' fixes (:mod:`fisher.experts.ekf`).
    Out-of-range actions are clipped to the action box (the velocity norm in
    sim1) and counted in ``info["action_clip_count"]``; NaN actions raise.
    """

    sim: str = "sim2"
    dt_s: float = table1.DT_S
    integrator: str = "rk4"
    v_max_mps: float = table1.V_MAX_MPS
    w_max_radps: float = table1.W_MAX_RADPS
    action_mode: str = "unicycle"
    n_obstacles_observed: int = table1.N_OBSTACLES_OBSERVED
    reward: RewardConfig = field(default_factory=RewardConfig)
    sonar: SonarParams = field(default_factory=SonarParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    lowlevel: LowLevelParams = field(default_factory=LowLevelParams)
    current: CurrentParams = field(default_factory=CurrentParams)
    sigma_range_m: float = 0.1
    sigma_bearing_rad: float = 0.01
    sigma_velocity_mps: float = 0.05
    lost_time_s: float = 2.0
    auv_collision_distance_m: float = 1.0
    randomize: bool = False
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    n_path_points: int = 1024
    target_source: str = "true"

    def __post_init__(self):
        if self.sim not in SIMS:
            raise ValueError(f"sim must be one of {SIMS}, got {self.sim!r}")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        if self.sim == "sim2" and self.action_mode != "unicycle":
            raise ValueError("action_mode must be 'unicycle' in sim2 (the action is [v_des, w_des])")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        checks = [("dt_s", self.dt_s > 0, "> 0"), ("v_max_mps", self.v_max_mps > 0, "> 0"),
                  ("w_max_radps", self.w_max_radps > 0, "> 0"), ("lost_time_s", self.lost_time_s > 0, "> 0"),
                  ("n_obstacles_observed", 0 <= self.n_obstacles_observed <= 16, "in [0, 16]"),
                  ("n_path_points", self.n_path_points >= 16, ">= 16"),
                  ("sigma_range_m", self.sigma_range_m >= 0, ">= 0"),
                  ("sigma_bearing_rad", self.sigma_bearing_rad >= 0, ">= 0"),
                  ("sigma_velocity_mps", self.sigma_velocity_mps >= 0, ">= 0"),
                  ("auv_collision_distance_m", self.auv_collision_distance_m >= 0, ">= 0")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"{name} must be {allowed}, got {getattr(self, name)!r}")
        # --- target_source (the EKF option) ---
        if self.target_source not in TARGET_SOURCES:
            raise ValueError(f"target_source must be one of {TARGET_SOURCES}, got {self.target_source!r}")
        if self.target_source == "ekf" and self.sim != "sim2":
            raise ValueError(f"target_source='ekf' needs sim='sim2' (sim1's fixes are exact: nothing to filter), "
                             f"got sim={self.sim!r}")
        # --- end target_source ---

    @property
    def limits(self) -> ActionLimits:
        """The action limits and control period; every controller reads them from here."""
        return ActionLimits(self.v_max_mps, self.w_max_radps, self.dt_s)

    @property
    def noisy(self) -> bool:
        """Sonar noise and current act only in sim2."""
        return self.sim == "sim2"

    @property
    def effective_current(self) -> CurrentParams:
        return self.current if self.sim == "sim2" else NO_CURRENT

    def obs_dim(self, n_agents: int) -> int:
        """4N + 2 N_o."""
        return 4 * n_agents + 2 * self.n_obstacles_observed


def config_with_overrides(sim: str, overrides: dict) -> EnvConfig:
    """EnvConfig for ``sim`` with keyword overrides.

    Any EnvConfig field may be overridden; ``reward_setting`` is a shortcut for
    ``reward=RewardConfig(setting=...)``.  sim1 defaults to the paper's
    velocity-vector action.  Unknown names raise, listing the allowed ones.
    """
    if sim not in SIMS:
        raise ValueError(f"sim must be one of {SIMS}, got {sim!r}")
    overrides = dict(overrides)
    names = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(overrides) - names - {"reward_setting"})
    if unknown:
        raise TypeError(f"unknown environment option(s) {unknown}; allowed: {sorted(names | {'reward_setting'})}")
    if "reward_setting" in overrides:
        base = overrides.get("reward", RewardConfig())
        overrides["reward"] = dataclasses.replace(base, setting=overrides.pop("reward_setting"))
    overrides.setdefault("action_mode", "velocity" if sim == "sim1" else "unicycle")
    return EnvConfig(sim=sim, **overrides)
