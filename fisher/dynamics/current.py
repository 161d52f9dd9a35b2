"""Ocean current: a constant mean plus a slow first-order Gauss-Markov variation.

c_{k+1} = c_mean + phi (c_k - c_mean) + sigma sqrt(1 - phi^2) n_k,
phi = exp(-dt / T): a stationary process with standard deviation ``sigma_mps``
per axis and correlation time ``time_constant_s``.  The noise n_k comes from the
counter-based generator in :mod:`fisher.sim.noise`, so the current of an
episode depends only on its seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CurrentParams:
    """World-frame current (m/s).  ``direction_rad`` None draws it per episode."""

    mean_speed_mps: float = 0.15
    direction_rad: float | None = None
    sigma_mps: float = 0.03
    time_constant_s: float = 60.0

    def __post_init__(self):
        if not 0.0 <= self.mean_speed_mps <= 1.5:
            raise ValueError(f"CurrentParams.mean_speed_mps must be in [0, 1.5] m/s, got {self.mean_speed_mps}")
        if self.sigma_mps < 0:
            raise ValueError(f"CurrentParams.sigma_mps must be >= 0, got {self.sigma_mps}")
        if not self.time_constant_s > 0:
            raise ValueError(f"CurrentParams.time_constant_s must be > 0, got {self.time_constant_s}")

    def ar_coefficients(self, dt_s: float) -> tuple[float, float]:
        """(phi, innovation std) of the discrete process for period dt_s."""
        phi = math.exp(-dt_s / self.time_constant_s)
        return phi, self.sigma_mps * math.sqrt(1.0 - phi * phi)

    def mean_vector(self, rng: np.random.Generator) -> np.ndarray:
        """Mean current (2,) m/s; the direction is drawn from ``rng`` when not fixed."""
        ang = rng.uniform(-math.pi, math.pi) if self.direction_rad is None else self.direction_rad
        return self.mean_speed_mps * np.array([math.cos(ang), math.sin(ang)])


NO_CURRENT = CurrentParams(mean_speed_mps=0.0, direction_rad=0.0, sigma_mps=0.0)
