"""The reward of Section III-D, in one place.

Raw terms for AUV i (the paper's signs; the weights carry the penalty):

* r_ti = max(d_i - d_min, 0): distance excess of AUV i over the tracking distance;
* r_tc = min_i r_ti: the team term.  The paper writes max_i, but says the
  cooperative setting "only requires that at least one AUV approach the
  target"; only the nearest AUV's term, the minimum, expresses that (SPEC.md);
* r_o = sum over other AUVs and obstacles closer than d_safe of (d_safe - d),
  obstacle distances measured to the surface;
* r_l = lambda_0 - min(lambda, lambda_max).

r_i = w1 (a r_tc + b r_ti) + w2 r_o + w3 r_l, with w1 = -0.25, w2 = -0.4 and
w3 = -0.2 / N: distance excess and closeness are penalised, lambda above
lambda_0 (up to lambda_max) rewarded.  Settings (a, b): cooperative (1, 0),
mixed (0.5, 0.5), split (0, 1).

The scalar functions below use only arithmetic, so the simulator's numba kernel
compiles the same lines; :func:`reward_from_terms` re-weights recorded terms
for any setting.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fisher import table1
from fisher.sim.names import REWARD_SETTINGS

# (a, b) of each setting, in the order of REWARD_SETTINGS: cooperative, mixed, split.
SETTINGS: dict[str, tuple[float, float]] = dict(zip(REWARD_SETTINGS, ((1.0, 0.0), (0.5, 0.5), (0.0, 1.0))))
TERM_NAMES = ("r_tc", "r_ti", "r_o", "r_l")


@dataclass(frozen=True)
class RewardConfig:
    """Table I weights and distances.  ``w3`` is w3_times_n / N."""

    setting: str = "cooperative"
    w1: float = table1.W1
    w2: float = table1.W2
    w3_times_n: float = table1.W3_TIMES_N
    d_min_m: float = table1.D_MIN_M
    d_safe_m: float = table1.D_SAFE_M
    lambda0_per_agent: float = table1.LAMBDA0_PER_AGENT
    lambda_max_per_agent: float = table1.LAMBDA_MAX_PER_AGENT

    def __post_init__(self):
        if self.setting not in SETTINGS:
            raise ValueError(f"reward setting must be one of {tuple(SETTINGS)}, got {self.setting!r}")
        if self.lambda_max_per_agent < self.lambda0_per_agent:
            raise ValueError("RewardConfig: lambda_max_per_agent must be >= lambda0_per_agent")

    @property
    def ab(self) -> tuple[float, float]:
        return SETTINGS[self.setting]


def tracking_term(distance_m, d_min_m):
    """r_ti: distance excess over d_min (m), 0 inside d_min."""
    e = distance_m - d_min_m
    return e if e > 0.0 else 0.0


def proximity_term(distance_m, d_safe_m):
    """One summand of r_o: d_safe - d when closer than d_safe (m), else 0."""
    e = d_safe_m - distance_m
    return e if e > 0.0 else 0.0


def consistency_term(lam, lambda0, lambda_max):
    """r_l = lambda_0 - min(lambda, lambda_max)."""
    return lambda0 - (lam if lam < lambda_max else lambda_max)


def combine(r_tc, r_ti, r_o, r_l, a, b, w1, w2, w3):
    """r_i = w1 (a r_tc + b r_ti) + w2 r_o + w3 r_l (scalars or arrays)."""
    return w1 * (a * r_tc + b * r_ti) + w2 * r_o + w3 * r_l


def reward_from_terms(terms, setting: str, n_agents: int, config: RewardConfig = RewardConfig()):
    """Rewards (...) of ``setting`` from recorded raw terms (..., 4) = [r_tc, r_ti, r_o, r_l]."""
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {tuple(SETTINGS)}, got {setting!r}")
    t = np.asarray(terms, float)
    a, b = SETTINGS[setting]
    return combine(t[..., 0], t[..., 1], t[..., 2], t[..., 3], a, b, config.w1, config.w2,
                   config.w3_times_n / n_agents)
