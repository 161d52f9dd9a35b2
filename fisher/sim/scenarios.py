"""Scenarios of Section V-B as data: target path, obstacles, start poses, and
the per-episode layout drawn from them.

A :class:`Scenario` is static geometry.  :func:`sample_layout` turns it into
the :class:`Layout` of one episode: the target path resampled uniformly in arc
length, the obstacles, the AUV start positions and the time limit, optionally
randomised as the paper does to diversify its demonstrations.  The simulator
engine reads only Layouts, so scenarios stay apart from the engine (as in VMAS).

Built-in scenarios (:func:`list_scenarios`)
-------------------------------------------
``"1"`` ... ``"4"``
    Fig. 5 of the paper, recovered from the PDF's vector paths
    (``tools/build_scenarios.py``): target speed 1.2 m/s, AUV1/AUV2 starting at
    the first points of the green/blue expert paths.  Episode lengths are
    path length / speed: about 860, 1630, 1640 and 1900 steps at dT = 0.08 s.
``"5"``
    Not drawn in the paper; our dense-obstacle variant: three radius-8 m
    obstacles, a 20 m gate the target passes through, then a swerve round the
    third obstacle.
``"2-cw"``, ``"2-ccw"``
    The CW/CCW multi-task pair of Fig. 10: scenario 2 as drawn (the target goes
    clockwise round the obstacle) and its mirror image y -> -y.
``"G1"``, ``"G2"``
    Generalisation generators, sparse (1-2 obstacles) and dense (3-4): every
    call of :func:`sample_layout` draws a fresh smooth target path of
    120-200 m, obstacles clear of it, and a target speed of 0.8-1.5 m/s.  Only
    the first point of their stored ``target_path`` is used (the target start).

JSON schema (user files and the built-in files in ``scenario_data/``)
----------------------------------------------------------------------
One JSON object; unknown keys are errors, so typos are caught::

    {
      "name": "my-scenario",                 # str, required
      "target_path": [[x, y], ...],          # required, >= 2 finite points, metres;
                                             #   first point = target start
      "target_speed_mps": 1.2,               # optional, in (0, 2.4]; default 1.2
      "obstacles": [                         # optional, default []
        {"center": [x, y], "radius_m": 8.0}  #   radius > 0, metres
      ],
      "auv_starts": [[x, y], ...],           # optional, absolute start positions, metres;
                                             #   used when it has >= N rows
      "start_heading_rad": 0.0,              # optional, heading of every vehicle at t = 0
      "duration_s": 140.0,                   # optional, > 0; default path length / speed
      "description": "...",                  # optional
      "generator": "G1"                      # optional, "G1" or "G2": draw layouts fresh
    }

Distances are metres, speeds m/s, angles rad, time s.  Obstacles are discs;
distances to them are measured to their surface (SPEC.md).

Checks (every error is a ValueError whose one line names the file, the field,
the value and what is allowed; a missing file is a FileNotFoundError)
---------------------------------------------------------------------------
* Numbers: finite, coordinates within +-MAX_COORDINATE_M (1e7 m), radii up to
  the same; integers too large for a float (10**400) are refused by name, and
  so are non-UTF-8 files and folders.
* Impossible geometry is refused: a given AUV start inside an obstacle or
  within START_CLEARANCE_M (1.0 m, the AUV collision distance of Table I /
  SPEC.md) of its surface, or two given starts closer than that to each
  other; :func:`sample_layout` applies the same test to the starts of the
  episode (the default rule's too) against its obstacles, randomised or not.
* A target path that enters an obstacle (a disc) is refused for the drawn
  geometry of a file or a Scenario: the formation has to follow the target
  12 m off, so such a file is a mistake, not a scenario.  Randomised layouts
  (:class:`RandomizationConfig`) can move obstacles and the path by a few
  metres; where that makes the path enter an obstacle, the layout is kept and
  ``warnings.warn`` says so (the built-ins keep 9.9 m clearance and never do;
  G1/G2 keep 10 m by construction).
* Duration: an episode lasts at most MAX_EPISODE_DURATION_S (3600 s, 45 000
  steps at 12.5 Hz; the longest built-in lasts 152 s) and, where
  :func:`sample_layout` is told dt_s, at most MAX_EPISODE_STEPS (50 000)
  steps.  That bounds an episode record (about 2 kB per step for 8 AUVs).
  A path longer than MAX_PATH_LENGTH_M (100 km) is refused.
* Paths keep their shape: the layout's path is uniform in arc length with
  at least ``n_path_points`` points, more where needed to keep its length
  within PATH_LENGTH_RTOL (0.1 %) of the drawn one (up to MAX_PATH_POINTS).
"""
from __future__ import annotations

import json
import math
import re
import warnings
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from fisher.table1 import AUV_COLLISION_DISTANCE_M, GENERATED_TARGET_SPEED_MPS
from fisher.table1 import TARGET_SPEED_MPS as DEFAULT_TARGET_SPEED_MPS
from fisher.table1 import V_MAX_MPS  # a target faster than the AUVs cannot be tracked

GENERATORS = ("G1", "G2")

_BUILTIN_NAMES = ("1", "2", "3", "4", "5", "G1", "G2", "2-cw", "2-ccw")

# Default start rule, in the target's start frame (x forward along start_heading_rad, y to port).
# N = 2: the paper's Fig. 5 offsets (AUV1 ahead-left, AUV2 further back on the right).
_FIG5_START_OFFSETS_M = np.array([[-10.0, 8.0], [-13.0, -8.0]])
# N >= 3: a straight row cannot hold 8 AUVs 8 m apart within 20 m of the target, so
# the rows bend into arcs centred on the target: up to 4 AUVs on an inner arc of
# radius 11 m (48 deg apart, chord 8.9 m) and the rest on an outer arc of radius 19 m
# between them.  The smallest distance between any two slots is 8.47 m, the largest
# distance to the target 19 m, inside the 25 m sonar detection radius.
_INNER_ARC_RADIUS_M = 11.0
_INNER_ARC_STEP_DEG = 48.0
_OUTER_ARC_RADIUS_M = 19.0
_OUTER_ARC_SLOTS_DEG = {1: (0.0,), 2: (-13.0, 13.0), 3: (-39.0, 0.0, 39.0), 4: (-39.0, -13.0, 13.0, 39.0)}
MAX_DEFAULT_AUVS = 8

_FINE_SPACING_M = 0.25  # working resolution for path perturbation and generation

# Limits of the loader (see "Checks" in the module docstring).
MAX_COORDINATE_M = 1e7  # |x|, |y| of every point and obstacle centre; radii up to this too
MAX_PATH_LENGTH_M = 1e5  # 100 km
MAX_EPISODE_DURATION_S = 3600.0  # 45 000 steps at 12.5 Hz
MAX_EPISODE_STEPS = 50_000  # bounds an episode record (about 2 kB per step for 8 AUVs)
MAX_PATH_POINTS = 2 ** 18  # 4 MiB of path per episode
PATH_LENGTH_RTOL = 1e-3  # resampling keeps the drawn length within 0.1 %
START_CLEARANCE_M = AUV_COLLISION_DISTANCE_M  # starts vs each other and vs obstacle surfaces


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class RandomizationConfig:
    """Demonstration diversity of Section V-B ("random fluctuations", "minor
    changes to the positions of obstacles", radius and speed changes, and an
    occasional deviation of the target from its path)."""

    path_jitter_m: float = 1.0  # peak smooth lateral perturbation of the target path
    deviation_prob: float = 0.3  # probability per episode of one smooth bump off the path
    deviation_amplitude_m: float = 6.0  # peak lateral size of that bump
    obstacle_jitter_m: float = 1.0  # obstacle centres move uniformly in [-j, j] per axis
    obstacle_radius_range_m: tuple[float, float] = (7.0, 9.0)
    target_speed_range_mps: tuple[float, float] = GENERATED_TARGET_SPEED_MPS

    def __post_init__(self):
        def real(name, value) -> float:
            try:
                v = _as_float(value, f"RandomizationConfig.{name}")
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ValueError(f"RandomizationConfig.{name} must be a finite number; got {_show(value)}")
            return v

        def pair(name) -> tuple[float, float]:
            value = getattr(self, name)
            if not isinstance(value, (tuple, list)) or len(value) != 2:
                raise ValueError(f"RandomizationConfig.{name} must be a pair (lo, hi); got {_show(value)}")
            return real(name, value[0]), real(name, value[1])

        for name in ("path_jitter_m", "deviation_amplitude_m", "obstacle_jitter_m"):
            if not real(name, getattr(self, name)) >= 0.0:
                raise ValueError(f"RandomizationConfig.{name} must be finite and >= 0; got {getattr(self, name)}")
        if not 0.0 <= real("deviation_prob", self.deviation_prob) <= 1.0:
            raise ValueError(f"RandomizationConfig.deviation_prob must be in [0, 1]; got {self.deviation_prob}")
        lo, hi = pair("obstacle_radius_range_m")
        if not (0.0 < lo <= hi <= MAX_COORDINATE_M):
            raise ValueError(f"RandomizationConfig.obstacle_radius_range_m must be 0 < lo <= hi; got {(lo, hi)}")
        lo, hi = pair("target_speed_range_mps")
        if not (0.0 < lo <= hi <= V_MAX_MPS):
            raise ValueError(
                f"RandomizationConfig.target_speed_range_mps must be 0 < lo <= hi <= {V_MAX_MPS}; got {(lo, hi)}"
            )


@dataclass(frozen=True, eq=False)
class Scenario:
    """Static geometry of a scenario.  Arrays are copied and made read-only.

    target_path_xy: (P, 2) polyline in metres, P >= 2, first point = target start.
    obstacles: (M, 3) rows [cx_m, cy_m, radius_m]; M may be 0 (shape (0, 3)).
    auv_starts_xy: (K, 2) absolute AUV start positions in metres, used when
        K >= n_agents; otherwise (or when None) the default start rule applies.
    start_heading_rad: heading of the target and every AUV at t = 0 (the paper
        starts everything facing +x).
    duration_s: episode time limit; None means path length / target speed.
    generator: "G1" or "G2" for scenarios whose layouts are drawn fresh for
        every episode; then only target_path_xy[0] (the start) is used.
    """

    name: str
    target_path_xy: np.ndarray
    obstacles: np.ndarray
    target_speed_mps: float = DEFAULT_TARGET_SPEED_MPS
    auv_starts_xy: np.ndarray | None = None
    start_heading_rad: float = 0.0
    duration_s: float | None = None
    description: str = ""
    generator: str | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"field 'name' must be a non-empty string; got {_show(self.name)}")
        path = _frozen_points(self.target_path_xy, "target_path")
        if path.shape[0] < 2:
            raise ValueError(f"field 'target_path' needs at least 2 points [x, y]; got {path.shape[0]}")
        length = polyline_length(path)
        if length <= 0.0:
            raise ValueError("field 'target_path' has zero length (all points coincide); allowed: a length > 0 m")
        if length > MAX_PATH_LENGTH_M:
            raise ValueError(f"field 'target_path' is {length:.6g} m long; allowed: at most {MAX_PATH_LENGTH_M:g} m")
        obstacles = _as_float_array(self.obstacles, "obstacles")
        if obstacles.size == 0:
            obstacles = np.zeros((0, 3))
        if obstacles.ndim != 2 or obstacles.shape[1] != 3:
            raise ValueError(f"field 'obstacles' must have shape (M, 3) rows [cx_m, cy_m, radius_m]; "
                             f"got {obstacles.shape}")
        if not np.all(np.isfinite(obstacles)):
            raise ValueError("field 'obstacles' must be finite numbers [cx_m, cy_m, radius_m]")
        for i, (cx, cy, r) in enumerate(obstacles):
            if not 0.0 < r <= MAX_COORDINATE_M:
                raise ValueError(f"field 'obstacles[{i}].radius_m' must be in (0, {MAX_COORDINATE_M:g}] m; got {r}")
            if max(abs(cx), abs(cy)) > MAX_COORDINATE_M:
                raise ValueError(f"field 'obstacles[{i}].center' must lie within +-{MAX_COORDINATE_M:g} m; "
                                 f"got {[cx, cy]}")
        obstacles.setflags(write=False)
        starts = None if self.auv_starts_xy is None else _frozen_points(self.auv_starts_xy, "auv_starts")
        if starts is not None and starts.shape[0] == 0:
            starts = None
        speed = _as_float(self.target_speed_mps, "target_speed_mps")
        if not (0.0 < speed <= V_MAX_MPS):
            raise ValueError(f"field 'target_speed_mps' must be in (0, {V_MAX_MPS}] m/s; got {speed}")
        heading = _as_float(self.start_heading_rad, "start_heading_rad")
        if not math.isfinite(heading):
            raise ValueError(f"field 'start_heading_rad' must be finite; got {heading}")
        duration = None if self.duration_s is None else _as_float(self.duration_s, "duration_s")
        if duration is not None and not (math.isfinite(duration) and 0.0 < duration <= MAX_EPISODE_DURATION_S):
            raise ValueError(f"field 'duration_s' must be in (0, {MAX_EPISODE_DURATION_S:g}] s; got {duration}")
        if self.generator is not None and self.generator not in GENERATORS:
            raise ValueError(f"field 'generator' must be one of {list(GENERATORS)} or absent; "
                             f"got {_show(self.generator)}")
        if not isinstance(self.description, str):
            raise ValueError(f"field 'description' must be a string; got {_show(self.description)}")
        if duration is None and self.generator is None and length / speed > MAX_EPISODE_DURATION_S:
            raise ValueError(
                f"field 'target_path' is {length:.6g} m long: at target_speed_mps = {speed} the episode would last "
                f"{length / speed:.6g} s; allowed: at most {MAX_EPISODE_DURATION_S:g} s (set duration_s, "
                "or a shorter path or a faster target)")
        if starts is not None:
            problem = _starts_problem(starts, obstacles, "auv_starts")
            if problem:
                raise ValueError(problem)
        if self.generator is None:  # generated paths are drawn fresh, clear of their obstacles
            problem = _path_problem(path, obstacles)
            if problem:
                raise ValueError(problem)
        for key, value in (
            ("target_path_xy", path),
            ("obstacles", obstacles),
            ("auv_starts_xy", starts),
            ("target_speed_mps", speed),
            ("start_heading_rad", heading),
            ("duration_s", duration),
        ):
            object.__setattr__(self, key, value)

    def path_length_m(self) -> float:
        """Length of the nominal target path in metres."""
        return polyline_length(self.target_path_xy)

    def start_positions(self, n_agents: int) -> np.ndarray:
        """(n_agents, 2) AUV start positions in metres.

        The stored auv_starts_xy when it has at least n_agents rows (the first
        n_agents are used); otherwise the default rule round the target start:
        the paper's Fig. 5 offsets for N = 2, two arcs behind the target for
        N = 3..8 (pairwise >= 8.47 m apart, all within 19 m of the target).
        """
        n = _check_n_agents(n_agents, self.auv_starts_xy)
        if self.auv_starts_xy is not None and self.auv_starts_xy.shape[0] >= n:
            return self.auv_starts_xy[:n].copy()
        return default_start_positions(self.target_path_xy[0], self.start_heading_rad, n)


@dataclass(frozen=True, eq=False)
class Layout:
    """The concrete geometry of one episode (what the simulator engine reads).

    target_path_xy: (P, 2) metres, uniformly spaced in arc length; row 0 is
        the target start, row -1 its end.  P >= n_path_points of
        :func:`sample_layout`, more when needed to keep the drawn length
        within 0.1 % (:func:`resample_path`), so P may differ between
        layouts; the simulator kernel takes rows of different P padded with
        NaN (:func:`fisher.sim.kernel.build_kernels`).
    path_length_m: length of that polyline, metres.
    target_speed_mps: the target's constant speed along the path.
    obstacles: (M, 3) rows [cx_m, cy_m, radius_m].
    auv_starts_xy: (N, 2) AUV start positions, metres.
    start_heading_rad: heading of the target and every AUV at t = 0.
    duration_s: episode time limit (truncation, not termination).
    """

    target_path_xy: np.ndarray
    path_length_m: float
    target_speed_mps: float
    obstacles: np.ndarray
    auv_starts_xy: np.ndarray
    start_heading_rad: float
    duration_s: float

    def __post_init__(self):
        for key in ("target_path_xy", "obstacles", "auv_starts_xy"):
            a = np.array(getattr(self, key), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, key, a)


# --------------------------------------------------------------------------- geometry helpers


def polyline_length(xy) -> float:
    """Length in metres of the polyline xy (P, 2)."""
    p = np.asarray(xy, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def resample_polyline(xy, n_points: int) -> np.ndarray:
    """(n_points, 2) points spaced uniformly in arc length along xy (P, 2).

    Both endpoints are kept and every point lies on the input polyline, at arc
    length k L / (n_points - 1).  The chords between consecutive points equal
    L / (n_points - 1) except where one cuts a vertex of the input, which
    shortens it by a factor cos(turn / 2) at most (1e-3 for a 5 deg turn).
    """
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2; got {n_points}")
    p = np.asarray(xy, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])  # repeated points would break np.interp
    p, seg = p[keep], seg[keep[1:]]
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n_points)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def resample_path(xy, min_points: int) -> np.ndarray:
    """(P, 2) points uniform in arc length along xy (P_in, 2), P >= min_points.

    P is min_points where that keeps the polyline's length within
    PATH_LENGTH_RTOL (0.1 %) of the input's; otherwise P grows until it does.
    Corners are what cost length: a chord across a vertex of turn theta is
    shorter by up to a factor cos(theta / 2), so the length lost falls like
    1 / P; each refinement aims at 80 % of the tolerance from the loss
    measured so far.  More than MAX_PATH_POINTS points raise ValueError.
    """
    n = int(min_points)
    if not 2 <= n <= MAX_PATH_POINTS:
        raise ValueError(f"n_path_points must be an integer in [2, {MAX_PATH_POINTS}]; got {min_points}")
    length = polyline_length(xy)
    while True:
        out = resample_polyline(xy, n)
        kept = polyline_length(out)
        if kept >= (1.0 - PATH_LENGTH_RTOL) * length:
            return out
        if n >= MAX_PATH_POINTS:
            raise ValueError(
                f"field 'target_path' ({length:.6g} m) has so many sharp corners that {MAX_PATH_POINTS} points "
                f"uniform in arc length keep only {kept:.6g} m of it; allowed: a path whose length "
                f"{MAX_PATH_POINTS} points keep within {PATH_LENGTH_RTOL:.1%} (fewer or gentler corners)")
        lost = 1.0 - kept / length
        n = min(max(n + 1, math.ceil(n * lost / (0.8 * PATH_LENGTH_RTOL))), MAX_PATH_POINTS)


def obstacle_clearance_m(path_xy, obstacles) -> float:
    """Smallest distance in metres from the polyline path_xy (P, 2) to the
    surface of any obstacle (M, 3); +inf without obstacles, negative inside one."""
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if obs.shape[0] == 0:
        return math.inf
    p = np.asarray(path_xy, dtype=float)
    a, b = p[:-1], p[1:]  # segments (S, 2)
    ab = b - a
    ab2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    c = obs[:, None, :2]  # (M, 1, 2)
    u = np.clip(np.sum((c - a) * ab, axis=2) / ab2, 0.0, 1.0)  # closest point parameter (M, S)
    d = np.linalg.norm(a + u[..., None] * ab - c, axis=2)
    return float(np.min(d.min(axis=1) - obs[:, 2]))


def _fmt_point(p) -> str:
    return f"[{p[0]:.6g}, {p[1]:.6g}]"


def _starts_problem(starts: np.ndarray, obstacles: np.ndarray, label: str) -> str | None:
    """Why AUV starts (K, 2) are impossible among obstacles (M, 3), or None: two starts
    within START_CLEARANCE_M of each other, or one inside or within START_CLEARANCE_M
    of an obstacle surface (both are a collision at the first step)."""
    limit = START_CLEARANCE_M
    if starts.shape[0] > 1:
        d = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=2)
        d[np.triu_indices(starts.shape[0])] = np.inf
        if d.min() <= limit:
            i, j = np.unravel_index(np.argmin(d), d.shape)
            return (f"field '{label}[{i}]' {_fmt_point(starts[i])} is {d[i, j]:.3g} m from {label}[{j}] "
                    f"{_fmt_point(starts[j])}; allowed: AUV starts more than {limit:g} m apart "
                    "(the AUV collision distance)")
    if obstacles.shape[0]:
        surf = np.linalg.norm(starts[:, None, :] - obstacles[None, :, :2], axis=2) - obstacles[None, :, 2]
        if surf.min() <= limit:
            i, k = np.unravel_index(np.argmin(surf), surf.shape)
            where = "inside" if surf[i, k] < 0 else f"{surf[i, k]:.3g} m from the surface of"
            return (f"field '{label}[{i}]' {_fmt_point(starts[i])} is {where} obstacles[{k}] "
                    f"(centre {_fmt_point(obstacles[k])}, radius {obstacles[k, 2]:g} m); allowed: AUV starts "
                    f"more than {limit:g} m from every obstacle surface")
    return None


def _path_problem(path: np.ndarray, obstacles: np.ndarray) -> str | None:
    """Why the target path is impossible among obstacles, or None: it enters one."""
    for k, ob in enumerate(obstacles):
        clearance = obstacle_clearance_m(path, ob[None, :])
        if clearance < 0.0:
            return (f"field 'target_path' passes through obstacles[{k}] (centre {_fmt_point(ob)}, radius "
                    f"{ob[2]:g} m), {-clearance:.3g} m inside its surface; allowed: a target path clear of "
                    "every obstacle")
    return None


def default_start_positions(target_start_xy, heading_rad: float, n_agents: int) -> np.ndarray:
    """(n_agents, 2) default AUV starts round the target start (metres).

    N = 2: Fig. 5 offsets (-10, +8) and (-13, -8) m in the target's start frame.
    N = 3..8: up to 4 AUVs on an arc of radius 11 m behind the target, the rest
    on an arc of radius 19 m, staggered (see the constants above).
    """
    n = _check_n_agents(n_agents, None)
    if n == 2:
        local = _FIG5_START_OFFSETS_M
    else:
        n_inner = min(n, 4)
        inner = [(k - (n_inner - 1) / 2.0) * _INNER_ARC_STEP_DEG for k in range(n_inner)]
        outer = list(_OUTER_ARC_SLOTS_DEG.get(n - n_inner, ()))
        angles = np.radians(180.0 + np.array(inner + outer))  # 180 deg = straight behind
        radii = np.array([_INNER_ARC_RADIUS_M] * n_inner + [_OUTER_ARC_RADIUS_M] * len(outer))
        local = radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(target_start_xy, dtype=float) + local @ rot.T


def _check_n_agents(n_agents, stored_starts) -> int:
    if isinstance(n_agents, bool) or not isinstance(n_agents, (int, np.integer)):
        raise ValueError(f"n_agents must be an integer >= 2; got {_show(n_agents)}")
    n = int(n_agents)
    if n < 2:
        raise ValueError(f"n_agents must be >= 2 (a multi-AUV team); got {n}")
    stored = 0 if stored_starts is None else stored_starts.shape[0]
    if n > MAX_DEFAULT_AUVS and n > stored:
        raise ValueError(
            f"n_agents = {_show(n)}: the default start rule places 2 to {MAX_DEFAULT_AUVS} AUVs; "
            f"give the scenario at least {_show(n)} auv_starts for more"
        )
    return n


def _as_float(value, field_name: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"field '{field_name}' must be a number; got {_show(value)}")
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"field '{field_name}' must be a finite number; got {_show(value)}") from None


def _as_float_array(value, field_name: str) -> np.ndarray:
    try:
        return np.array(value, dtype=float)
    except OverflowError:
        raise ValueError(f"field '{field_name}' holds an integer too large for a float; allowed: finite numbers") \
            from None
    except (TypeError, ValueError) as e:
        raise ValueError(f"field '{field_name}' must be numbers ({e})") from None


def _frozen_points(value, field_name: str) -> np.ndarray:
    a = _as_float_array(value, field_name)
    if a.size == 0:
        a = a.reshape(0, 2)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"field '{field_name}' must be a list of [x, y] points; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"field '{field_name}' must hold finite numbers (no NaN or inf)")
    if a.size and np.abs(a).max() > MAX_COORDINATE_M:
        i = int(np.argmax(np.abs(a).max(axis=1)))
        raise ValueError(f"field '{field_name}[{i}]' must lie within +-{MAX_COORDINATE_M:g} m; "
                         f"got {_fmt_point(a[i])}")
    a.setflags(write=False)
    return a


def _label(key) -> str:
    """A dict key as it may appear in a one-line message: plain names as they are, others as repr."""
    return key if isinstance(key, str) and key.isidentifier() else _show(key)


def _show(value, limit: int = 80) -> str:
    """repr(value), shortened; never fails (an int of 5000 digits has no repr)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 1000:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    try:
        text = repr(value)
    except Exception:  # e.g. ValueError: an int too long to print, RecursionError
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _tangents_normals(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents and left normals (P, 2) of a uniformly sampled path."""
    t = np.gradient(path, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    return t, np.column_stack([-t[:, 1], t[:, 0]])


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 -> 1 ramp with zero slope at both ends, for x in [0, 1] (clipped)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _fine_path(path_xy: np.ndarray) -> np.ndarray:
    n = max(int(math.ceil(polyline_length(path_xy) / _FINE_SPACING_M)) + 1, 2)
    return resample_polyline(path_xy, n)


# --------------------------------------------------------------------------- episode layouts


def sample_layout(
    scenario: Scenario,
    n_agents: int,
    rng: np.random.Generator,
    randomize: bool = False,
    randomization: RandomizationConfig = RandomizationConfig(),
    n_path_points: int = 1024,
    dt_s: float | None = None,
) -> Layout:
    """The layout of one episode of ``scenario`` with ``n_agents`` AUVs.

    randomize=False gives the nominal geometry (the path resampled uniformly
    in arc length, see :func:`resample_path`: n_path_points points, more where
    that would shorten it by more than 0.1 %) and does not touch rng.
    randomize=True applies RandomizationConfig: target speed drawn in range,
    obstacle centres jittered and radii redrawn, a smooth lateral jitter of the
    path (zero at the start, so the start formation stays valid), and with
    probability deviation_prob one raised-cosine bump off the path.  Generator
    scenarios (G1, G2) draw a fresh path and obstacles on every call whatever
    randomize says.  Every random number comes from rng, so one seed gives one
    layout.

    Raises ValueError (naming the scenario) when an AUV start is within
    START_CLEARANCE_M of another or of an obstacle surface, when the episode
    would last more than MAX_EPISODE_DURATION_S, or, with ``dt_s`` given, more
    than MAX_EPISODE_STEPS steps of dt_s.  A randomised path that enters an
    obstacle is kept, with a warning (see the module docstring).
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario (see get_scenario); got {type(scenario).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)); got {type(rng).__name__}")
    if (isinstance(n_path_points, bool) or not isinstance(n_path_points, (int, np.integer))
            or not 2 <= n_path_points <= MAX_PATH_POINTS):
        raise ValueError(f"n_path_points must be an integer in [2, {MAX_PATH_POINTS}]; got {_show(n_path_points)}")
    if dt_s is not None and not (isinstance(dt_s, (int, float, np.floating)) and math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be a finite number > 0 (or None); got {_show(dt_s)}")
    starts = scenario.start_positions(n_agents)  # validates n_agents before any rng draw

    if scenario.generator is not None:
        path, obstacles, speed = _generate(scenario, starts, rng, randomization)
    elif randomize:
        path, obstacles, speed = _randomize(scenario, rng, randomization)
    else:
        path, obstacles, speed = scenario.target_path_xy, scenario.obstacles, scenario.target_speed_mps
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)

    def fail(what: str):
        raise ValueError(f"scenario {scenario.name!r}, {n_agents} AUVs: {what}")

    label = "auv_starts" if scenario.auv_starts_xy is not None and scenario.auv_starts_xy.shape[0] >= n_agents \
        else "default start"
    problem = _starts_problem(starts, obstacles, label)
    if problem:
        fail(problem + (" (after randomising the obstacles)" if randomize and scenario.generator is None else ""))
    if scenario.generator is None and randomize:
        problem = _path_problem(path, obstacles)
        if problem:
            warnings.warn(f"scenario {scenario.name!r}, randomised layout: {problem}", stacklevel=2)

    try:
        path = resample_path(path, int(n_path_points))
    except ValueError as e:
        fail(str(e))
    length = polyline_length(path)
    duration = scenario.duration_s if scenario.duration_s is not None else length / speed
    if duration > MAX_EPISODE_DURATION_S:
        fail(f"the episode would last {duration:.6g} s (path {length:.6g} m at {speed:.3g} m/s); "
             f"allowed: at most {MAX_EPISODE_DURATION_S:g} s")
    if dt_s is not None and math.ceil(duration / dt_s - 1e-9) > MAX_EPISODE_STEPS:
        fail(f"the episode of {duration:.6g} s is {math.ceil(duration / dt_s - 1e-9)} steps of dt_s = {dt_s} s; "
             f"allowed: at most {MAX_EPISODE_STEPS} steps (a longer dt_s or a shorter episode)")
    return Layout(
        target_path_xy=path,
        path_length_m=length,
        target_speed_mps=float(speed),
        obstacles=obstacles,
        auv_starts_xy=starts,
        start_heading_rad=scenario.start_heading_rad,
        duration_s=float(duration),
    )


def _randomize(scenario: Scenario, rng: np.random.Generator, cfg: RandomizationConfig):
    """Perturbed (path, obstacles, speed) of a fixed scenario; see sample_layout."""
    speed = rng.uniform(*cfg.target_speed_range_mps)

    obstacles = scenario.obstacles.copy()
    m = obstacles.shape[0]
    obstacles[:, :2] += rng.uniform(-cfg.obstacle_jitter_m, cfg.obstacle_jitter_m, size=(m, 2))
    obstacles[:, 2] = rng.uniform(*cfg.obstacle_radius_range_m, size=m)

    path = _fine_path(scenario.target_path_xy)
    s = np.arange(path.shape[0]) * (polyline_length(path) / (path.shape[0] - 1))
    _, normal = _tangents_normals(path)

    # Smooth jitter: a few long-wavelength sines, peak <= path_jitter_m, faded in over
    # the first 15 m so the target starts where the start formation expects it.
    lam = rng.uniform(40.0, 100.0, size=3)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=3)
    weight = rng.uniform(0.5, 1.0, size=3)
    jitter = np.sin(2.0 * np.pi * s[:, None] / lam + phase) @ weight / weight.sum()
    offset = cfg.path_jitter_m * jitter * _smoothstep(s / 15.0)
    base = path + offset[:, None] * normal

    # Occasional deviation: one raised-cosine bump, 30-60 m long.  It may push the target
    # toward an obstacle only while the path keeps 10 m of clearance (or, where the
    # jittered path already comes closer, no less than it had), so a bump never steers
    # the target into an obstacle; if neither side qualifies the episode has no bump.
    # The draws happen whether or not there is a bump: changing deviation_prob then
    # leaves every other random quantity of a seed unchanged.
    deviate = rng.random() < cfg.deviation_prob
    width = rng.uniform(30.0, 60.0)
    s0 = rng.uniform(15.0, max(s[-1] - width - 10.0, 15.0))
    side = rng.choice([-1.0, 1.0])
    if deviate and cfg.deviation_amplitude_m > 0.0 and s[-1] > width + 25.0:
        u = np.clip((s - s0) / width, 0.0, 1.0)
        bump = cfg.deviation_amplitude_m * 0.5 * (1.0 - np.cos(2.0 * np.pi * u))
        required = min(obstacle_clearance_m(base, obstacles), 10.0)
        for sign in (side, -side):
            candidate = base + (sign * bump)[:, None] * normal
            if obstacle_clearance_m(candidate, obstacles) >= required:
                return candidate, obstacles, speed
    return base, obstacles, speed


@dataclass(frozen=True)
class _GeneratorSpec:
    """How G1/G2 draw a layout.  The path is a random sequence of straight runs and
    circular arcs, like the hand-made scenarios; its heading stays within +-90 deg of
    the start heading, so it never doubles back and cannot cross itself."""

    n_obstacles: tuple[int, int]  # inclusive range
    path_length_range_m: tuple[float, float] = (120.0, 200.0)
    lead_in_m: float = 20.0  # straight start: the formation settles before the first turn
    straight_range_m: tuple[float, float] = (10.0, 30.0)
    arc_radius_range_m: tuple[float, float] = (20.0, 40.0)
    arc_turn_range_deg: tuple[float, float] = (30.0, 90.0)
    max_heading_deg: float = 90.0
    curvature_smoothing_m: float = 8.0  # moving average of curvature: no steps in heading rate
    path_clearance_m: float = 10.0  # obstacle surface to the target path: a formation 12 m out can pass
    start_clearance_m: float = 10.0  # obstacle surface to the target and AUV starts
    obstacle_gap_m: float = 4.0  # obstacle surface to obstacle surface
    lateral_extra_m: float = 10.0  # obstacles sit path_clearance_m + U(0, this) off the path


_GENERATOR_SPECS = {"G1": _GeneratorSpec(n_obstacles=(1, 2)), "G2": _GeneratorSpec(n_obstacles=(3, 4))}


def _generate(scenario: Scenario, starts: np.ndarray, rng: np.random.Generator, cfg: RandomizationConfig):
    """Fresh (path, obstacles, speed) for a G1/G2 scenario."""
    spec = _GENERATOR_SPECS[scenario.generator]
    speed = rng.uniform(*cfg.target_speed_range_mps)
    for _ in range(50):  # a path that leaves no room for its obstacles is simply redrawn
        path = _random_path(scenario.target_path_xy[0], scenario.start_heading_rad, spec, rng)
        obstacles = _place_obstacles(path, starts, spec, cfg, rng)
        if obstacles is not None:
            return path, obstacles, speed
    raise RuntimeError(f"scenario {scenario.name}: could not place obstacles clear of 50 random paths")


def _random_path(start_xy, heading0: float, spec: _GeneratorSpec, rng: np.random.Generator) -> np.ndarray:
    """(P, 2) smooth random path at _FINE_SPACING_M from start_xy, heading0 (rad)."""
    length = rng.uniform(*spec.path_length_range_m)
    ds = _FINE_SPACING_M
    n = int(math.ceil(length / ds)) + 1
    curvature = np.zeros(n)
    heading_limit = math.radians(spec.max_heading_deg)
    heading = 0.0  # relative to heading0, at the end of the pieces drawn so far
    i = int(spec.lead_in_m / ds)
    while i < n:
        i += int(rng.uniform(*spec.straight_range_m) / ds)
        radius = rng.uniform(*spec.arc_radius_range_m)
        turn = math.radians(rng.uniform(*spec.arc_turn_range_deg)) * rng.choice([-1.0, 1.0])
        if abs(heading + turn) > heading_limit:
            turn = -turn  # |heading| <= limit and |turn| <= limit, so the flip is inside
        j = min(i + int(abs(turn) * radius / ds), n)
        curvature[i:j] = math.copysign(1.0 / radius, turn)
        heading += curvature[i:j].sum() * ds
        i = j
    k = max(int(spec.curvature_smoothing_m / ds), 1)
    curvature = np.convolve(curvature, np.ones(k) / k, mode="same")
    theta = heading0 + np.concatenate([[0.0], np.cumsum(curvature[:-1]) * ds])
    steps = ds * np.column_stack([np.cos(theta), np.sin(theta)])
    return np.asarray(start_xy, dtype=float) + np.concatenate([[[0.0, 0.0]], np.cumsum(steps[:-1], axis=0)])


def _place_obstacles(path, starts, spec: _GeneratorSpec, cfg: RandomizationConfig, rng) -> np.ndarray | None:
    """(M, 3) obstacles beside the path, or None when one cannot be placed.

    Obstacle j sits in the j-th of M equal stretches of the path (after the lead-in),
    so they are spread along it, on a random side, its surface path_clearance_m to
    path_clearance_m + lateral_extra_m off the path.
    """
    lo, hi = spec.n_obstacles
    m = int(rng.integers(lo, hi + 1))
    length = polyline_length(path)
    s_path = np.linspace(0.0, length, path.shape[0])
    _, normal = _tangents_normals(path)
    keep_clear = np.vstack([path[:1], starts])
    edges = np.linspace(spec.lead_in_m + 10.0, length - 10.0, m + 1)
    placed: list[np.ndarray] = []
    for j in range(m):
        for _ in range(100):
            s = rng.uniform(edges[j], edges[j + 1])
            radius = rng.uniform(*cfg.obstacle_radius_range_m)
            lateral = radius + spec.path_clearance_m + rng.uniform(0.0, spec.lateral_extra_m)
            k = int(np.searchsorted(s_path, s))
            centre = path[k] + rng.choice([-1.0, 1.0]) * lateral * normal[k]
            ob = np.array([[centre[0], centre[1], radius]])
            if obstacle_clearance_m(path, ob) < spec.path_clearance_m:
                continue  # the path bends back toward it elsewhere
            if np.min(np.linalg.norm(keep_clear - centre, axis=1)) - radius < spec.start_clearance_m:
                continue
            if any(np.hypot(*(centre - q[:2])) - radius - q[2] < spec.obstacle_gap_m for q in placed):
                continue
            placed.append(ob[0])
            break
        else:
            return None
    return np.array(placed).reshape(-1, 3)


# --------------------------------------------------------------------------- JSON and names

_ALLOWED_KEYS = (
    "name",
    "target_path",
    "target_speed_mps",
    "obstacles",
    "auv_starts",
    "start_heading_rad",
    "duration_s",
    "description",
    "generator",
)
_OBSTACLE_KEYS = ("center", "radius_m")


def scenario_to_dict(s: Scenario) -> dict:
    """The JSON-schema dict of s (plain lists and floats; see the module docstring)."""
    d = {
        "name": s.name,
        "target_path": s.target_path_xy.tolist(),
        "target_speed_mps": s.target_speed_mps,
        "obstacles": [{"center": [cx, cy], "radius_m": r} for cx, cy, r in s.obstacles.tolist()],
    }
    if s.auv_starts_xy is not None:
        d["auv_starts"] = s.auv_starts_xy.tolist()
    d["start_heading_rad"] = s.start_heading_rad
    if s.duration_s is not None:
        d["duration_s"] = s.duration_s
    if s.description:
        d["description"] = s.description
    if s.generator is not None:
        d["generator"] = s.generator
    return d


def scenario_from_dict(d, source: str = "<dict>") -> Scenario:
    """Scenario from a JSON-schema dict; ValueError names source, field, value and what is allowed."""

    def fail(field_name: str, what: str):
        raise ValueError(f"{source}: field '{field_name}' {what}")

    if not isinstance(d, dict):
        raise ValueError(f"{source}: a scenario must be a JSON object {{...}}; got {type(d).__name__}")
    unknown = sorted(_label(k) for k in d if not (isinstance(k, str) and k in _ALLOWED_KEYS))
    if unknown:
        fail(unknown[0], f"is not a scenario field; allowed fields: {', '.join(_ALLOWED_KEYS)}")
    for required in ("name", "target_path"):
        if required not in d:
            fail(required, "is required")
    if not isinstance(d["name"], str) or not d["name"].strip():
        fail("name", f"must be a non-empty string; got {_show(d['name'])}")
    # The name goes into file names (datasets, records) and labels: no path separators or spaces.
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]*", d["name"]):
        fail("name", f"may hold only letters, digits and . _ + - (it names output files); got {_show(d['name'])}")

    path = _points_field(d["target_path"], "target_path", fail)
    if len(path) < 2:
        fail("target_path", f"needs at least 2 points [x, y]; got {len(path)}")
    if polyline_length(path) <= 0.0:
        fail("target_path", "has zero length (all points coincide); allowed: a length > 0 m")

    speed = _number_field(d.get("target_speed_mps", DEFAULT_TARGET_SPEED_MPS), "target_speed_mps", fail)
    if not 0.0 < speed <= V_MAX_MPS:
        fail("target_speed_mps", f"must be in (0, {V_MAX_MPS}] m/s; got {speed}")

    raw_obstacles = d.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        fail("obstacles", f'must be a list of {{"center": [x, y], "radius_m": r}}; got {_show(raw_obstacles)}')
    obstacles = []
    for i, ob in enumerate(raw_obstacles):
        where = f"obstacles[{i}]"
        if not isinstance(ob, dict):
            fail(where, f'must be an object {{"center": [x, y], "radius_m": r}}; got {_show(ob)}')
        extra = sorted(_label(k) for k in ob if not (isinstance(k, str) and k in _OBSTACLE_KEYS))
        if extra:
            fail(f"{where}.{extra[0]}", f"is not an obstacle field; allowed: {', '.join(_OBSTACLE_KEYS)}")
        for key in _OBSTACLE_KEYS:
            if key not in ob:
                fail(f"{where}.{key}", "is required")
        cx, cy = _point_field(ob["center"], f"{where}.center", fail)
        r = _number_field(ob["radius_m"], f"{where}.radius_m", fail)
        if not 0.0 < r <= MAX_COORDINATE_M:
            fail(f"{where}.radius_m", f"must be in (0, {MAX_COORDINATE_M:g}] m; got {r}")
        obstacles.append((cx, cy, r))

    starts = None
    if "auv_starts" in d:
        starts = _points_field(d["auv_starts"], "auv_starts", fail)
        if not starts:
            fail("auv_starts", "must hold at least one point [x, y] (or be left out)")

    heading = _number_field(d.get("start_heading_rad", 0.0), "start_heading_rad", fail)
    duration = None
    if "duration_s" in d:
        duration = _number_field(d["duration_s"], "duration_s", fail)
        if not 0.0 < duration <= MAX_EPISODE_DURATION_S:
            fail("duration_s", f"must be in (0, {MAX_EPISODE_DURATION_S:g}] s; got {duration}")
    description = d.get("description", "")
    if not isinstance(description, str):
        fail("description", f"must be a string; got {_show(description)}")
    generator = d.get("generator")
    if generator is not None and not (isinstance(generator, str) and generator in GENERATORS):
        fail("generator", f"must be one of {', '.join(GENERATORS)} (or left out); got {_show(generator)}")

    try:
        return Scenario(
            name=d["name"],
            target_path_xy=np.array(path),
            obstacles=np.array(obstacles, dtype=float).reshape(-1, 3),
            target_speed_mps=speed,
            auv_starts_xy=None if starts is None else np.array(starts),
            start_heading_rad=heading,
            duration_s=duration,
            description=description,
            generator=generator,
        )
    except ValueError as e:  # the geometry checks: the message names the field
        raise ValueError(f"{source}: {e}") from None


class _HugeInt:
    """A JSON integer too long to convert (json.loads refuses > 4300 digits)."""

    def __init__(self, digits: int):
        self.digits = digits

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"


def _parse_int(text: str):
    return int(text) if len(text) <= 1000 else _HugeInt(len(text.lstrip("-")))


def _number_field(value, field_name, fail) -> float:
    # bool is an int in Python; "true" for a radius is a typo, not 1.0
    if isinstance(value, _HugeInt):
        fail(field_name, f"must be a finite number; got {value!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        fail(field_name, f"must be a number; got {_show(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range, e.g. 10**400
        fail(field_name, f"must be a finite number; got {_show(value)} (beyond the float range)")
    if not math.isfinite(number):
        fail(field_name, f"must be finite (no NaN or Infinity); got {number}")
    return number


def _point_field(value, field_name, fail) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        fail(field_name, f"must be a point [x, y] in metres; got {_show(value)}")
    x, y = _number_field(value[0], field_name, fail), _number_field(value[1], field_name, fail)
    if max(abs(x), abs(y)) > MAX_COORDINATE_M:
        fail(field_name, f"must lie within +-{MAX_COORDINATE_M:g} m; got [{x:g}, {y:g}]")
    return x, y


def _points_field(value, field_name, fail) -> list[tuple[float, float]]:
    if not isinstance(value, list):
        fail(field_name, f"must be a list of [x, y] points in metres; got {_show(value)}")
    return [_point_field(p, f"{field_name}[{i}]", fail) for i, p in enumerate(value)]


def load_scenario_json(path) -> Scenario:
    """Scenario from a JSON file (schema in the module docstring).

    Malformed content (also a binary file, a folder, JSON nested too deep)
    raises ValueError naming the file, the field and what is allowed; a
    missing file raises FileNotFoundError naming it.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise ValueError(f"{path}: is a folder, not a scenario file; allowed: a .json file or a built-in name")
        if path.exists() and not path.is_file():
            raise ValueError(f"{path}: not a regular file; allowed: a .json scenario file")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such scenario file") from None
    except OSError as e:  # e.g. a name too long, no permission
        raise ValueError(f"{path}: cannot be read ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a text file (byte {e.start} is not UTF-8); "
                         "allowed: a UTF-8 JSON scenario file") from None
    try:
        data = json.loads(text, parse_int=_parse_int)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    except (ValueError, RecursionError) as e:
        raise ValueError(f"{path}: not valid JSON ({type(e).__name__}: {str(e)[:200]})") from None
    return scenario_from_dict(data, source=str(path))


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return list(_BUILTIN_NAMES)


def get_scenario(name_or_path) -> Scenario:
    """A built-in scenario by name, or a user scenario from a .json file.

    Names are forgiving: 1, "1", "scenario1", "Scenario 1", "G1", "g1",
    "2-cw", "2_CCW".  A Scenario passes through unchanged.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    if isinstance(name_or_path, Path):
        return load_scenario_json(name_or_path)
    if isinstance(name_or_path, (int, np.integer)) and not isinstance(name_or_path, bool):
        name_or_path = str(int(name_or_path)) if abs(int(name_or_path)) < 10 ** 6 else _show(int(name_or_path))
    if isinstance(name_or_path, str):
        if name_or_path.lower().endswith(".json") or "/" in name_or_path or "\\" in name_or_path:
            return load_scenario_json(name_or_path)
        key = re.sub(r"[\s_]+", "-", name_or_path.strip().lower())  # "Scenario 2_CCW" -> "scenario-2-ccw"
        key = re.sub(r"^scenario-?", "", key)
        canonical = {n.lower(): n for n in _BUILTIN_NAMES}.get(key)
        if canonical is not None:
            return _load_builtin(canonical)
    raise ValueError(
        f"scenario: unknown scenario {_show(name_or_path)}; allowed: {', '.join(_BUILTIN_NAMES)} "
        "(also 'scenario1', 'g1', ...) or a path to a .json file"
    )


@lru_cache(maxsize=None)
def _load_builtin(name: str) -> Scenario:
    # Scenarios are immutable (read-only arrays), so one cached copy can be shared.
    ref = resources.files("fisher.sim") / "scenario_data" / f"{name}.json"
    data = json.loads(ref.read_text(encoding="utf-8"))
    return scenario_from_dict(data, source=f"fisher/sim/scenario_data/{name}.json")
