"""Typed configuration of the tracking environments, with the paper's defaults."""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from fisher.dynamics.current import NO_CURRENT, CurrentParams
from fisher.dynamics.discretize import INTEGRATORS
from fisher.dynamics.params import LowLevelParams, VehicleParams
from fisher.dynamics.stability import max_stable_dt
from fisher import table1
from fisher.sim.names import SIMS
from fisher.sim.reward import RewardConfig
from fisher.sim.scenarios import MAX_PATH_POINTS, RandomizationConfig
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

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The unicycle action box: low (2,) = [0, -w_max], high (2,) = [v_max, w_max] (m/s, rad/s)."""
        return np.array([0.0, -self.w_max_radps]), np.array([self.v_max_mps, self.w_max_radps])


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
    estimate of a filter fusing all AUVs' fixes (:mod:`fisher.sim.estimation`).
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
    auv_collision_distance_m: float = table1.AUV_COLLISION_DISTANCE_M
    randomize: bool = False
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    n_path_points: int = 1024  # the least number of target-path points; more where the length needs them
    target_source: str = "true"

    def __post_init__(self):
        """Refuse every bad value with one line naming the field, the value and what is allowed."""
        _check_choice("sim", self.sim, SIMS)
        _check_choice("action_mode", self.action_mode, ACTION_MODES)
        if self.sim == "sim2" and self.action_mode != "unicycle":
            raise ValueError(f"action_mode must be 'unicycle' in sim2 (the action is [v_des, w_des]), "
                             f"got {self.action_mode!r}")
        _check_choice("integrator", self.integrator, INTEGRATORS)
        _check_choice("target_source", self.target_source, TARGET_SOURCES)
        for name, lo, open_lo in (("dt_s", 0.0, True), ("v_max_mps", 0.0, True), ("w_max_radps", 0.0, True),
                                  ("lost_time_s", 0.0, True), ("sigma_range_m", 0.0, False),
                                  ("sigma_bearing_rad", 0.0, False), ("sigma_velocity_mps", 0.0, False),
                                  ("auv_collision_distance_m", 0.0, False)):
            _check_real(name, getattr(self, name), lo, open_lo)
        if self.lost_time_s < self.dt_s:
            raise ValueError(f"lost_time_s = {self.lost_time_s!r} s is shorter than one step; "
                             f"allowed: a finite number >= dt_s = {self.dt_s!r} s")
        _check_int("n_obstacles_observed", self.n_obstacles_observed, 0, 16)
        _check_int("n_path_points", self.n_path_points, 16, MAX_PATH_POINTS)
        if not isinstance(self.randomize, (bool, np.bool_)):
            raise ValueError(f"randomize must be True or False, got {self.randomize!r}")
        for name, cls in (("reward", RewardConfig), ("sonar", SonarParams), ("vehicle", VehicleParams),
                          ("lowlevel", LowLevelParams), ("current", CurrentParams),
                          ("randomization", RandomizationConfig)):
            _check_nested(name, getattr(self, name), cls)
        if self.target_source == "ekf" and self.sim != "sim2":
            raise ValueError(f"target_source='ekf' needs sim='sim2' (sim1's fixes are exact: nothing to filter), "
                             f"got sim={self.sim!r}")
        if self.sim == "sim2":  # sim1 moves particles exactly: no integrator to destabilise
            bound = max_stable_dt(self.vehicle, self.lowlevel, self.integrator,
                                  float(self.v_max_mps), float(self.w_max_radps))
            if self.dt_s > bound:
                raise ValueError(
                    f"dt_s = {self.dt_s!r} s is too long for the {self.integrator} step of this vehicle under its "
                    f"low-level controller (it diverges); allowed: 0 < dt_s <= {bound:.4f} s, the largest stable "
                    f"dt for {self.integrator} (fisher.dynamics.stability.max_stable_dt)")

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



def _check_choice(name: str, value, allowed: tuple) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _check_real(name: str, value, lo: float, open_lo: bool) -> None:
    """A finite real number (not bool, not str) > lo (open_lo) or >= lo."""
    sign = ">" if open_lo else ">="
    allowed = f"a finite number {sign} {lo:g}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be {allowed}, got {value!r} ({type(value).__name__})")
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range
        raise ValueError(f"{name} must be {allowed}, got an integer of {len(str(abs(int(value))))} digits") from None
    if not math.isfinite(v) or not (v > lo if open_lo else v >= lo):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _check_int(name: str, value, lo: int, hi: int) -> None:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        shown = (value if not isinstance(value, int) or abs(value) < 10 ** 30
                 else f"an integer of {len(str(value))} digits")
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {shown!r}")


def _check_nested(name: str, value, cls) -> None:
    """value is a cls whose real-number fields are all finite (None allowed where the field says so)."""
    if not isinstance(value, cls):
        raise ValueError(f"{name} must be a {cls.__name__}, got {type(value).__name__}")
    for f in dataclasses.fields(value):
        v = getattr(value, f.name)
        items = v if isinstance(v, tuple) else (v,)
        for item in items:
            if isinstance(item, (bool, np.bool_, str)) or item is None:
                continue
            if not isinstance(item, (numbers.Real, np.floating, np.integer)):
                raise ValueError(f"{name}.{f.name} must be a number, got {item!r}")
            try:
                finite = math.isfinite(item)
            except OverflowError:
                finite = False
            if not finite:
                raise ValueError(f"{name}.{f.name} must be finite, got {v!r}")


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
