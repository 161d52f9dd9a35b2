"""Pure-pursuit baseline: steer at the target, keep its speed.

Each AUV aims at its own point beside the target (lateral slots spaced
``spacing_m`` apart across the target's heading) so that the AUVs do not pile
onto one spot, and regulates its speed to sit ``standoff`` behind that point,
with the standoff chosen so that its distance to the target is d_min.  It
knows nothing of obstacles: it is the floor the experts must beat.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.sim.batch import WorldState
from fisher.table1 import D_MIN_M, V_MAX_MPS, W_MAX_RADPS


@dataclass
class PursuitPolicy:
    """Pure pursuit for the (v_des, w_des) action; in sim1 "velocity" mode it
    outputs the velocity vector towards its aim point instead.  The action
    limits are the env's (``env.config.limits``), read at :meth:`reset`."""

    d_min_m: float = D_MIN_M
    spacing_m: float = 14.0
    k_speed_per_s: float = 0.3
    k_heading_per_s: float = 1.5
    name: str = "pursuit"

    def __post_init__(self):
        self.v_max_mps, self.w_max_radps, self.velocity_action = V_MAX_MPS, W_MAX_RADPS, False

    def reset(self, env) -> None:
        c = env.config
        self.v_max_mps, self.w_max_radps = c.limits.v_max_mps, c.limits.w_max_radps
        self.velocity_action = c.sim == "sim1" and c.action_mode == "velocity"
        # Give each AUV the slot on its own side of the target, so no paths cross.
        w = env.world()
        th = math.atan2(w.target_vel[1], w.target_vel[0])
        side = (w.auv_state[:, :2] - w.target_pos) @ np.array([-math.sin(th), math.cos(th)])
        n = len(side)
        slots = self.spacing_m * ((n - 1) / 2.0 - np.arange(n))  # left (+) to right (-)
        self._lateral = np.empty(n)
        self._lateral[np.argsort(-side)] = slots

    def act(self, obs: np.ndarray, world: WorldState) -> np.ndarray:
        """Actions (N, 2) from the true world state (obs unused)."""
        p = world.auv_state[:, :2]
        psi = world.auv_state[:, 2]
        n = len(p)
        vt = world.target_vel
        speed_t = float(np.hypot(*vt))
        th = math.atan2(vt[1], vt[0]) if speed_t > 1e-6 else 0.0
        lateral = getattr(self, "_lateral", None)
        if lateral is None or len(lateral) != n:
            lateral = self.spacing_m * ((n - 1) / 2.0 - np.arange(n))
        normal = np.array([-math.sin(th), math.cos(th)])
        aim = world.target_pos + lateral[:, None] * normal
        standoff = np.sqrt(np.maximum(self.d_min_m ** 2 - lateral ** 2, 0.0))
        e = aim - p
        dist = np.hypot(e[:, 0], e[:, 1])
        v = np.clip(speed_t + self.k_speed_per_s * (dist - standoff), 0.0, self.v_max_mps)
        if self.velocity_action:
            return v[:, None] * e / np.maximum(dist, 1e-9)[:, None]
        head_err = wrap_angle(np.arctan2(e[:, 1], e[:, 0]) - psi)
        w = np.clip(self.k_heading_per_s * head_err, -self.w_max_radps, self.w_max_radps)
        return np.stack([v * np.maximum(np.cos(head_err), 0.0), w], axis=1)
