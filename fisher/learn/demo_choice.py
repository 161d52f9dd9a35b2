"""Which demonstration conditions MAIGDT on a layout that no demonstration was recorded on (G1, G2).

SPEC.md: in G1/G2 the demonstrations come only from scenarios 1-5.  The rule
here uses what a mission planner knows before the start, the obstacle chart
and the target's start pose, and nothing of the future target path:

1. Express every obstacle in the frame of the target's start (origin at its
   position, x along its initial velocity): the layout's "chart" (M, 3)
   [x_m, y_m, radius_m].
2. The distance between two charts is the cost of the best one-to-one
   matching of their obstacles (Hungarian; a pair costs the distance of the
   centres plus the difference of the radii, m) plus ``UNMATCHED_COST_M``
   per obstacle left unmatched, so the obstacle count dominates and, among
   layouts with the same count, the nearest arrangement wins.
3. Condition on the library demonstration of least distance (the first on
   ties, i.e. the library's order: scenario, then episode).

:class:`DemonstrationChoicePolicy` applies the rule at every ``reset(env)``.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from fisher.learn.maigdt import MAIGDT, MAIGDTPolicy, demonstration_observations

UNMATCHED_COST_M = 100.0  # larger than any centre distance within a sonar radius (25 m) of the path


def obstacle_chart(obstacles, target_pos, target_vel) -> np.ndarray:
    """(M, 3) obstacles [x_m, y_m, radius_m] in the target's start frame (x along ``target_vel``).

    obstacles (M, 3) world [cx_m, cy_m, radius_m]; target_pos (2,) m; target_vel (2,) m/s (a
    zero velocity keeps the world's axes)."""
    obs = np.asarray(obstacles, float).reshape(-1, 3)
    v = np.asarray(target_vel, float)
    heading = float(np.arctan2(v[1], v[0])) if np.hypot(*v) > 1e-9 else 0.0
    c, s = np.cos(heading), np.sin(heading)
    rel = obs[:, :2] - np.asarray(target_pos, float)
    xy = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)
    return np.concatenate([xy, obs[:, 2:3]], axis=1)


def chart_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Matching distance (m) between two charts (M, 3) and (P, 3): see the module docstring."""
    a, b = np.asarray(a, float).reshape(-1, 3), np.asarray(b, float).reshape(-1, 3)
    unmatched = abs(len(a) - len(b)) * UNMATCHED_COST_M
    if len(a) == 0 or len(b) == 0:
        return unmatched
    cost = (np.linalg.norm(a[:, None, :2] - b[None, :, :2], axis=-1) + np.abs(a[:, None, 2] - b[None, :, 2]))
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].sum()) + unmatched


def record_chart(record) -> np.ndarray:
    """The chart of a recorded episode (an EpisodeRecord: its obstacles and target at t = 0)."""
    return obstacle_chart(record.obstacles, record.target_pos[0], record.target_vel[0])


def choose_demonstration(charts, chart) -> int:
    """Index of the library chart nearest to ``chart`` (the first of equals)."""
    if len(charts) == 0:
        raise ValueError("the demonstration library is empty")
    return int(np.argmin([chart_distance(c, chart) for c in charts]))


class DemonstrationChoicePolicy:
    """MAIGDT conditioned, episode by episode, on the library demonstration the rule picks.

    ``library``: EpisodeRecords recorded with observations (e.g. the episodes of the
    ``fisher demos`` datasets of scenarios 1-5); ``labels`` (optional) name them.  After
    ``reset(env)``, ``chosen`` is the index picked for that episode's layout."""

    def __init__(self, model: MAIGDT, library, labels=None, name: str = "maigdt-choice"):
        self.model, self.name = model, name
        self.library = list(library)
        if not self.library:
            raise ValueError("the demonstration library is empty")
        self.labels = list(labels) if labels is not None else [f"{r.scenario}/seed {r.seed}" for r in self.library]
        self.charts = [record_chart(r) for r in self.library]
        self._policies: dict[int, MAIGDTPolicy] = {}
        self.chosen: int | None = None
        self._active: MAIGDTPolicy | None = None

    def reset(self, env) -> None:
        w = env.world()
        self.chosen = choose_demonstration(self.charts, obstacle_chart(w.obstacles, w.target_pos, w.target_vel))
        if self.chosen not in self._policies:
            demo = demonstration_observations(self.library[self.chosen])
            self._policies[self.chosen] = MAIGDTPolicy(self.model, demo, name=self.name)
        self._active = self._policies[self.chosen]
        self._active.reset(env)

    def act(self, obs: np.ndarray, world=None) -> np.ndarray:
        if self._active is None:
            raise RuntimeError("call reset(env) before act")
        return self._active.act(obs, world)
