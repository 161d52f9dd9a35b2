"""Formation planning shared by the APF and MPC experts: where each AUV should be.

Both experts hold the same formation behind the target, follow the target's
trail into single file where the water is narrow and hand the slots to the
AUVs the same way; this module is that part, defined once.  Positions are
world-frame metres unless said otherwise; a slot in the *track frame* is a
pair (b, lat): b metres behind the target, lat metres to its left (port).

Shapes
    :func:`fit_shape` scales a shape to a given algebraic connectivity and
    slides it so that its nearest slot is d_min from the target.
    :func:`formation_slots` gives the nominal shape, a regular N-gon with its
    front edge facing the target (N = 2: a segment across the track, 3: a
    triangle, 4: a square), scaled to the connectivity of N AUVs all
    ``pair_spacing_m`` apart (:data:`EXPERT_PAIR_SPACING_M`, the paper's
    expert values 100.1 / 150.2 / 200.2), and its single-file column of the
    same connectivity.  :func:`squeeze_table` gives the refitted shapes in
    between.
Trail
    :class:`Trail`, the target's observed track as a polyline in arc length,
    carried on straight beyond the target; :meth:`Trail.slots_at` places
    track-frame slots on it.
Assignment
    :func:`assign_slots`: slots to AUVs by least total squared distance.
Adapting to obstacles, two planners on the pieces above:
    :class:`SqueezePlanner` (the APF expert's): the formation bends along the
    trail and squeezes into the column ahead of narrow water.
    :class:`RotateSqueezePlanner` (the MPC expert's): a rigid formation that
    rotates about the target or blends into the column, chosen each step by
    the clearance of its candidates.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment

from fisher.sim.batch import WorldState
from fisher.sim.connectivity import algebraic_connectivity
from fisher.sim.sonar import SonarParams, pairwise_snr_db
from fisher.table1 import D_MIN_M

# The pairwise distance whose SNR, a(14.02 m) = 50.05 dB, makes N AUVs at equal spacing
# reach the paper's expert consistency N a = 100.1 / 150.2 / 200.2 (SPEC.md).
EXPERT_PAIR_SPACING_M = 14.02


# ==================================================================== shapes
def fit_shape(b, lat, d_min_m: float, lambda_target: float,
              sonar: SonarParams = SonarParams()) -> tuple[np.ndarray, np.ndarray]:
    """Fit a formation shape to the two figures the expert must hold.

    (b (N,), lat (N,)) in metres behind / left of the target is scaled about its
    centroid until its algebraic connectivity is ``lambda_target`` (lambda falls
    monotonically as every distance grows, so the scale is unique), then slid
    along the track until its nearest slot is ``d_min_m`` from the target (or
    level with the target, if the shape is wider than that).  Returns (b, lat).
    """
    p = np.stack([np.asarray(b, float), np.asarray(lat, float)], axis=1)
    centre = p.mean(axis=0)
    q = p - centre
    d = np.linalg.norm(q[:, None] - q[None], axis=-1)[np.triu_indices(len(q), 1)]
    if d.min() <= 1e-9 * max(d.max(), 1e-300):
        raise ValueError("formation shape has two slots at the same place")

    def gap(k):
        return algebraic_connectivity(centre + k * q, sonar) - lambda_target

    k_lo, k_hi = 0.5 / d.min(), 500.0 / d.max()
    if not gap(k_lo) > 0.0 > gap(k_hi):
        raise ValueError(f"no scale of this formation has connectivity {lambda_target:.1f} "
                         f"(nearest pair 0.5 m .. farthest 500 m)")
    p = centre + brentq(gap, k_lo, k_hi, xtol=1e-9) * q

    # Sliding back makes every slot (all level with or behind the target) farther, so one root.
    def near(shift):
        return float(np.hypot(p[:, 0] + shift, p[:, 1]).min()) - d_min_m

    lo = -p[:, 0].min()
    shift = lo if near(lo) >= 0.0 else brentq(near, lo, lo + d_min_m + 1.0, xtol=1e-9)
    return p[:, 0] + shift, p[:, 1]


@functools.lru_cache(maxsize=64)
def squeeze_table(n: int, d_min_m: float, pair_spacing_m: float, sonar: SonarParams, n_grid: int):
    """Shapes along the squeeze at sigma = linspace(0, 1, n_grid), cached per formation:
    (b (S, N), lat (S, N)) track frame, m; row 0 the column, row S-1 the nominal polygon.
    The arrays are read-only (they are shared through the cache)."""
    lam = n * float(pairwise_snr_db(pair_spacing_m, sonar))
    # Nominal: a regular N-gon with an edge across the track, facing the target.
    theta = np.pi / n + 2.0 * np.pi * np.arange(n) / n  # from straight ahead; front edge at +-pi/n
    b_nom, l_nom = fit_shape(-np.cos(theta), np.sin(theta), d_min_m, lam, sonar)
    # Column: single file on the trail.  Order front to back, left before right, so the
    # squeeze moves every slot back and inward without two of them swapping places.
    b_line, _ = fit_shape(np.arange(n, dtype=float), np.zeros(n), d_min_m, lam, sonar)
    b_col = np.empty(n)
    b_col[np.lexsort((-l_nom, b_nom))] = b_line
    # In between, straight-line blends refitted: a blend alone would pull the slots
    # together (more lambda) and bring the front ones nearer the target.  Fitted on a
    # fine grid, then resampled so that equal steps of sigma move the farthest-moving
    # slot equal distances: at a constant sigma rate the morph runs at an even pace.
    raw = np.linspace(0.0, 1.0, 4 * (n_grid - 1) + 1)
    b_raw, l_raw = np.empty((len(raw), n)), np.empty((len(raw), n))
    for g, s in enumerate(raw):
        if s == 0.0:
            b_raw[g], l_raw[g] = b_col, 0.0
        elif s == 1.0:
            b_raw[g], l_raw[g] = b_nom, l_nom
        else:
            b_raw[g], l_raw[g] = fit_shape(b_col + s * (b_nom - b_col), s * l_nom, d_min_m, lam, sonar)
    step = np.hypot(np.diff(b_raw, axis=0), np.diff(l_raw, axis=0)).max(axis=1)  # farthest-moving slot
    travel = np.concatenate([[0.0], np.cumsum(step)])
    at = np.interp(np.linspace(0.0, travel[-1], n_grid), travel, np.arange(len(raw)))
    i = np.minimum(at.astype(int), len(raw) - 2)
    f = (at - i)[:, None]
    b_tab = (1.0 - f) * b_raw[i] + f * b_raw[i + 1]
    l_tab = (1.0 - f) * l_raw[i] + f * l_raw[i + 1]
    for a in (b_tab, l_tab):
        a.setflags(write=False)
    return b_tab, l_tab


def formation_slots(n: int, d_min_m: float = D_MIN_M, pair_spacing_m: float = EXPERT_PAIR_SPACING_M,
                    sonar: SonarParams = SonarParams(),
                    column_min_gap_m: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nominal slots of N AUVs and their column places.

    Returns (b (N,), lat (N,), b_column (N,)): metres behind and left of the
    target for the regular N-gon whose front edge faces the target at d_min_m,
    with algebraic connectivity N a(pair_spacing_m); and where each slot goes in
    the single-file column (lat = 0) of the same connectivity, the lead d_min_m
    behind.  ``column_min_gap_m`` > 0 widens the column's spacing to at least
    that (a separation constraint the lambda-matched spacing would break:
    6.47 m for N = 4), at the price of some connectivity.
    """
    b_tab, l_tab = squeeze_table(int(n), float(d_min_m), float(pair_spacing_m), sonar, 2)
    b, lat, b_col = b_tab[1].copy(), l_tab[1].copy(), b_tab[0].copy()
    if n > 1 and column_min_gap_m > 0.0:
        gap = (b_col.max() - b_col.min()) / (n - 1)  # the column is evenly spaced
        if gap < column_min_gap_m:
            rank = np.argsort(np.argsort(b_col))
            b_col = b_col.min() + column_min_gap_m * rank
    return b, lat, b_col


def assign_slots(auv_xy, slot_xy) -> np.ndarray:
    """perm (N,): AUV i flies slot perm[i], the assignment of least total squared distance.

    auv_xy, slot_xy (N, 2), m.  If all AUVs moved to their slots on straight
    lines in the same time, no two would come closer than they start or end
    (Turpin et al., CAPT, 2014), and no AUV is sent the long way round past
    another.
    """
    auv_xy, slot_xy = np.asarray(auv_xy, float), np.asarray(slot_xy, float)
    cost = ((auv_xy[:, None, :] - slot_xy[None]) ** 2).sum(axis=-1)
    _, perm = linear_sum_assignment(cost)
    return perm


def surface_distance(x, y, obstacles) -> np.ndarray:
    """Distance (..., M), m, of the points (x, y) (each (...,)) to the surface of each
    obstacle (M, 3) [cx, cy, radius] (negative inside)."""
    obstacles = np.asarray(obstacles, float)
    return (np.hypot(np.asarray(x)[..., None] - obstacles[:, 0], np.asarray(y)[..., None] - obstacles[:, 1])
            - obstacles[:, 2])


# ===================================================================== trail
class Trail:
    """The target's observed track: a polyline parameterised by arc length (m).

    At reset it is seeded with a straight line ``back_m`` long behind the
    target (where it came from, as far as anyone can tell); each step appends
    the target's position.  :meth:`points` interpolates it at arc lengths and
    carries on straight beyond the target, along the smoothed heading
    (``hx``, ``hy``: the unit chord over the last ``window_m`` metres) or a
    given direction.  Arc lengths before the seed's start hold its first point,
    so ``back_m`` must cover the farthest slot behind the target.
    """

    def __init__(self, pos, heading_xy, back_m: float, window_m: float, capacity: int = 4096):
        k = int(math.ceil(back_m)) + 1
        s = np.linspace(0.0, back_m, k)
        cap = max(capacity, 2 * k)
        self.s, self.x, self.y = np.empty(cap), np.empty(cap), np.empty(cap)
        self.s[:k] = s
        self.x[:k] = pos[0] - heading_xy[0] * (back_m - s)
        self.y[:k] = pos[1] - heading_xy[1] * (back_m - s)
        self.n = k
        self.window_m = window_m
        self.hx, self.hy = float(heading_xy[0]), float(heading_xy[1])

    @property
    def end_s(self) -> float:
        """Arc length (m) of the target's present position."""
        return float(self.s[self.n - 1])

    def append(self, pos) -> None:
        """Add the target's position (2,) (ignored if it has not moved)."""
        n = self.n
        d = math.hypot(pos[0] - self.x[n - 1], pos[1] - self.y[n - 1])
        if d < 1e-9:  # np.interp needs strictly growing arc length
            return
        if n == len(self.s):
            for name in ("s", "x", "y"):
                old = getattr(self, name)
                new = np.empty(2 * len(old))
                new[:n] = old
                setattr(self, name, new)
        self.s[n] = self.s[n - 1] + d
        self.x[n], self.y[n] = pos[0], pos[1]
        self.n = n + 1
        S = self.s[:n + 1]
        back = S[-1] - self.window_m
        hx = pos[0] - np.interp(back, S, self.x[:n + 1])
        hy = pos[1] - np.interp(back, S, self.y[:n + 1])
        hn = math.hypot(hx, hy)
        if hn > 1e-9:
            self.hx, self.hy = hx / hn, hy / hn

    def points(self, s_q, direction=None):
        """Trail points (px, py), each shaped like s_q, at arc lengths s_q (m); beyond the
        target straight on along ``direction`` (a unit vector (2,); default the smoothed heading)."""
        n = self.n
        S = self.s[:n]
        end = S[-1]
        px = np.interp(s_q, S, self.x[:n])
        py = np.interp(s_q, S, self.y[:n])
        ahead = np.asarray(s_q) - end
        if ahead.max() > 0.0:  # np.interp holds the end value; go on straight from there
            hx, hy = (self.hx, self.hy) if direction is None else (direction[0], direction[1])
            ahead = np.maximum(ahead, 0.0)
            px = px + ahead * hx
            py = py + ahead * hy
        return px, py

    def slots_at(self, s_anchor, b, lat, target_xy=None):
        """World positions (x (K,), y (K,)) of track-frame slots (b, l) (each (K,)) whose
        target sits at trail arc length s_anchor + b (K,): the present target (at
        ``target_xy``, if given), or its predicted place.

        The anchor is the trail point about b metres (straight line) behind that
        target position, the lateral offset lat is taken across the chord from the
        anchor to it.  The chord is the target's heading smoothed over the last
        b metres, and it keeps a front slot sqrt(b^2 + lat^2) = d_min from the
        target even where the path weaves and the trail's own normal would swing
        the slot about.
        """
        k = len(s_anchor)
        if target_xy is None:
            px, py = self.points(np.concatenate([s_anchor, s_anchor + b]))
            tx, ty = px[k:], py[k:]
        else:  # the present target: the end of the trail, no need to look it up
            px, py = self.points(s_anchor)
            tx, ty = target_xy[0], target_xy[1]
        # On a bend the chord is shorter than the arc: move the anchor back by the
        # difference (one fixed-point step; the chord grows about 1:1 with the arc).
        chord = np.hypot(tx - px[:k], ty - py[:k])
        ax, ay = self.points(s_anchor - (b - chord))
        ux, uy = tx - ax, ty - ay
        un = np.hypot(ux, uy)
        if un.min() < 0.5:  # a slot level with the target: no chord, use the target's heading
            short = un < 0.5
            ux, uy = np.where(short, self.hx, ux), np.where(short, self.hy, uy)
            un = np.where(short, 1.0, un)
        return ax - lat * uy / un, ay + lat * ux / un


def _target_heading(world: WorldState, fallback: float) -> float:
    """Heading (rad) of the target's velocity, or ``fallback`` when it is (nearly) still."""
    v = world.target_vel
    return math.atan2(v[1], v[0]) if math.hypot(v[0], v[1]) > 1e-6 else float(fallback)


# ========================================================= the APF's planner
# Shapes along the squeeze are fitted at this many sigmas and interpolated between.
SQUEEZE_GRID = 21


class SqueezePlanner:
    """Track-frame formation that squeezes into single file ahead of narrow water (APF).

    A slot is a track-frame pair (b, lat) placed on the trail by
    :meth:`Trail.slots_at`, so the formation bends with the target's path.  A
    squeeze factor sigma in [0, 1] takes every slot from its nominal place
    (sigma = 1) to the single-file column (sigma = 0) through the refitted
    shapes of :func:`squeeze_table`, paced so that equal steps of sigma move
    the farthest-moving slot equally far.  sigma changes only so fast that no
    slot moves faster than ``morph_speed_mps`` relative to the target, so it is
    chosen ahead of time: every ``squeeze_period_s``, the largest of
    ``squeeze_levels`` candidates for which every slot, carried forward with
    the target (along the trail, then straight on) over a full morph plus
    ``lookahead_margin_s``, keeps ``slot_clearance_m`` from every obstacle
    surface (a wider shape than the present one by ``squeeze_hysteresis_m``
    more); where no candidate does, the largest with the best clearance.
    Slots go to AUVs once, at :meth:`reset`, by :func:`assign_slots`.
    """

    def __init__(self, d_min_m: float, pair_spacing_m: float, slot_clearance_m: float, morph_speed_mps: float,
                 lookahead_margin_s: float, squeeze_levels: int, squeeze_period_s: float,
                 squeeze_hysteresis_m: float, heading_window_m: float):
        self.d_min_m, self.pair_spacing_m = float(d_min_m), float(pair_spacing_m)
        self.slot_clearance_m, self.morph_speed_mps = slot_clearance_m, morph_speed_mps
        self.lookahead_margin_s, self.squeeze_levels = lookahead_margin_s, squeeze_levels
        self.squeeze_period_s, self.squeeze_hysteresis_m = squeeze_period_s, squeeze_hysteresis_m
        self.heading_window_m = heading_window_m

    def reset(self, world: WorldState, dt_s: float, sonar: SonarParams, start_heading_rad: float) -> None:
        """Seed the trail, assign the slots and pick the first sigma (the widest shape the
        water allows, without hysteresis).  ``start_heading_rad`` is used while the target
        is still."""
        n = world.auv_state.shape[0]
        self.dt_s = float(dt_s)
        b_tab, l_tab = squeeze_table(n, self.d_min_m, self.pair_spacing_m, sonar, SQUEEZE_GRID)
        b_nom, l_nom = b_tab[-1], l_tab[-1]
        th = _target_heading(world, start_heading_rad)
        # Enough straight trail behind the start for the rearmost slot and its anchor correction.
        self.trail = Trail(world.target_pos, (math.cos(th), math.sin(th)),
                           back_m=2.0 * b_tab.max() + self.heading_window_m + 10.0, window_m=self.heading_window_m)
        slot_xy = np.stack(self.trail.slots_at(self.trail.end_s - b_nom, b_nom, l_nom, world.target_pos), axis=1)
        perm = assign_slots(world.auv_state[:, :2], slot_xy)
        self.b_tab, self.l_tab = b_tab[:, perm], l_tab[:, perm]  # (S, N): AUV i's slot along the squeeze
        # sigma moves every slot at most morph_speed_mps relative to the target; the check
        # looks one full morph (plus a margin) ahead, in steps of about 3 s.
        per_sigma = np.hypot(np.diff(b_tab, axis=0), np.diff(l_tab, axis=0)).max() * (SQUEEZE_GRID - 1)
        self.sigma_rate_per_s = self.morph_speed_mps / max(per_sigma, 1e-9)
        self.lookahead_s = 1.0 / self.sigma_rate_per_s + self.lookahead_margin_s
        self.levels = np.linspace(0.0, 1.0, self.squeeze_levels)
        self.taus = np.linspace(0.0, self.lookahead_s, int(math.ceil(self.lookahead_s / 3.0)) + 1)
        self.sigma = 1.0
        self.sigma = self._goal = self._squeeze_target(world, math.hypot(*world.target_vel))
        self._check_every = max(1, int(round(self.squeeze_period_s / self.dt_s)))
        self._until_check = self._check_every

    @property
    def n(self) -> int:
        return self.b_tab.shape[1]

    def step(self, world: WorldState) -> np.ndarray:
        """Record the target, move sigma one step and return the slots (N, 2), world frame, m
        (row i: AUV i's)."""
        self.trail.append(world.target_pos)
        vt = world.target_vel
        # Toward the safe candidate at the rate limit.  The candidate is re-chosen every
        # squeeze_period_s: it looks a whole morph ahead, finer is pointless.
        self._until_check -= 1
        if self._until_check <= 0:
            self._goal = self._squeeze_target(world, math.hypot(vt[0], vt[1]))
            self._until_check = self._check_every
        step = self.sigma_rate_per_s * self.dt_s
        self.sigma += min(max(self._goal - self.sigma, -step), step)
        b, lat = self.slot_bl(self.sigma)
        return np.stack(self.trail.slots_at(self.trail.end_s - b, b, lat, world.target_pos), axis=1)

    def slot_bl(self, sigma):
        """Track-frame (b, l) per AUV for squeeze factor(s) sigma: scalar -> (N,), (G,) -> (G, N)."""
        x = np.asarray(sigma, float) * (SQUEEZE_GRID - 1)
        i = np.minimum(x.astype(int), SQUEEZE_GRID - 2)
        f = (x - i)[..., None]
        return ((1.0 - f) * self.b_tab[i] + f * self.b_tab[i + 1],
                (1.0 - f) * self.l_tab[i] + f * self.l_tab[i + 1])

    def _squeeze_target(self, world: WorldState, target_speed: float) -> float:
        """Largest candidate sigma whose slots, carried forward over the lookahead,
        keep slot_clearance_m from every obstacle surface (else the largest with the
        best clearance)."""
        obst = world.obstacles
        if len(obst) == 0 or self.slot_clearance_m == 0:
            return 1.0
        b, lat = self.slot_bl(self.levels)  # (G, N)
        # The target moves on along its trail (straight on past its present position).
        s_tgt = self.trail.end_s + target_speed * self.taus  # (J,)
        shape = b.shape + self.taus.shape
        bb = np.broadcast_to(b[..., None], shape).ravel()
        x, y = self.trail.slots_at((s_tgt - b[..., None]).ravel(), bb, np.broadcast_to(lat[..., None], shape).ravel())
        score = surface_distance(x, y, obst).reshape(len(self.levels), -1).min(axis=1)  # (G,)
        need = min(self.slot_clearance_m, score.max())
        # Hysteresis: opening wider than now needs a margin more, or sigma would chatter
        # between two levels whose clearance sits at the threshold.
        need = need + np.where(self.levels > self.sigma + 1e-9, self.squeeze_hysteresis_m, 0.0)
        ok = np.flatnonzero(score >= need - 1e-9)
        return float(self.levels[ok.max()]) if len(ok) else 0.0


# ========================================================= the MPC's planner
class RotateSqueezePlanner:
    """A rigid formation that rotates about the target or blends into the column (MPC).

    Two shapes: the nominal one of :func:`formation_slots` (target frame,
    x forward, y to port) carried along the constant-velocity target
    prediction and rotated by beta about the target, and the single-file
    column on the target's :class:`Trail` (a path the target has just flown, so
    it is clear of obstacles) at the column places of :func:`formation_slots`
    with ``column_min_gap_m``.  A blend s in [0, 1] goes from the column (0) to
    the nominal shape (1); in the target frame the along-track part blends with
    s^2 and the lateral part with s, so the AUVs first drop back into line and
    then close in sideways, keeping their spacing on the way.

    Each step, :meth:`update` scores candidates, beta in [-90, 90] deg at s = 1
    and s in {0, .25, .5, .75} at beta = 0 (rotate or squeeze, never both: a
    rotated shape blended into the column can put two slots on one spot).  A
    candidate's cost: squared shortfalls of the clearance ``clearance_m`` +
    ``slot_margin_m`` by any slot over ``lookahead_s``, and of ``clearance_m``
    along each AUV's straight run to its slot (heavy), plus the distance from
    the nominal shape (a column is cheaper than flanking the target) and from
    the current (s, beta) (hysteresis).  The current (s, beta) then moves
    towards the best candidate along the "L" at ``rate_s`` per s and
    ``rate_beta`` rad/s, so slots never outrun the AUVs.  ``adapt=False``
    keeps the nominal shape everywhere.
    """

    def __init__(self, n: int, dt_env_s: float, d_min_m: float, clearance_m: float, slot_margin_m: float,
                 column_min_gap_m: float, pair_spacing_m: float = EXPERT_PAIR_SPACING_M,
                 sonar: SonarParams = SonarParams(), adapt: bool = True, rate_s: float = 0.12,
                 rate_beta: float = math.radians(6.0), lookahead_s: float = 12.0):
        self.n, self.dt = n, dt_env_s
        self.clearance_m, self.slot_margin_m, self.adapt = clearance_m, slot_margin_m, adapt
        b, lat, self.lags = formation_slots(n, d_min_m, pair_spacing_m, sonar, column_min_gap_m)
        self.nominal = np.stack([-b, lat], axis=1)  # (n, 2) target frame: x forward, y to port
        # Rotate or squeeze, not both: a rotated formation blended into the (unrotated) column
        # can put two slots on one spot, so candidates and the state (s, beta) stay on the
        # "L" {s = 1} u {beta = 0}.
        b_grid = np.radians(np.arange(-90.0, 91.0, 10.0))
        s_grid = np.linspace(0.0, 0.75, 4)
        self.cand_s = np.concatenate([np.ones_like(b_grid), s_grid])
        self.cand_b = np.concatenate([b_grid, np.zeros_like(s_grid)])
        self.check_times = np.linspace(0.0, lookahead_s, 7)
        self.rate_s, self.rate_beta = rate_s, rate_beta

    def reset(self, world: WorldState, heading: float) -> np.ndarray:
        """Start at the nominal shape, seed the trail straight back along ``heading`` (rad);
        returns perm (n,): AUV i flies slot perm[i] (:func:`assign_slots`)."""
        self.s, self.beta = 1.0, 0.0
        # Enough straight trail behind the start for the rearmost column place.
        self.trail = Trail(world.target_pos, (math.cos(heading), math.sin(heading)),
                           back_m=float(self.lags.max()) + 10.0, window_m=3.0)
        c, s = math.cos(heading), math.sin(heading)
        slots = world.target_pos + self.nominal @ np.array([[c, s], [-s, c]])
        return assign_slots(world.auv_state[:, :2], slots)

    def observe(self, world: WorldState) -> None:
        """Record the target's position (its track, for the column)."""
        self.trail.append(np.asarray(world.target_pos, float))

    def references(self, world: WorldState, heading: float, times, s=None, beta=None) -> np.ndarray:
        """Slot positions (C, n, T, 2), world frame, m, at ``times`` (T,) s from now for the
        candidates (s, beta) (arrays of C; default: the current pair, C = 1); ``heading``
        (rad) is the target's."""
        s = np.atleast_1d(self.s if s is None else s).astype(float)
        beta = np.atleast_1d(self.beta if beta is None else beta).astype(float)
        times = np.asarray(times, float)
        tp, tv = np.asarray(world.target_pos, float), np.asarray(world.target_vel, float)
        c, sn = math.cos(heading), math.sin(heading)
        R = np.array([[c, -sn], [sn, c]])  # target frame -> world
        # nominal: rotated by beta, carried along the constant-velocity prediction
        cb, sb = np.cos(beta)[:, None], np.sin(beta)[:, None]
        ox, oy = self.nominal[:, 0], self.nominal[:, 1]
        off = np.stack([cb * ox - sb * oy, sb * ox + cb * oy], axis=-1)  # (C, n, 2) target frame
        pred = tp + times[:, None] * tv  # (T, 2)
        nom = pred[None, None] + (off @ R.T)[:, :, None, :]  # (C, n, T, 2)
        # column: on the target's trail, lags[i] behind where the target will be (beyond
        # its present position: the constant-velocity prediction, like the nominal shape)
        speed = float(np.hypot(*tv))
        ahead = tv / max(speed, 1e-6)
        px, py = self.trail.points(self.trail.end_s + speed * times[None, :] - self.lags[:, None], ahead)
        col = np.stack([px, py], axis=-1)  # (n, T, 2)
        d = (nom - col[None]) @ R  # blend in the target frame
        d = np.stack([d[..., 0] * s[:, None, None] ** 2, d[..., 1] * s[:, None, None]], axis=-1)
        return col[None] + d @ R.T

    def update(self, world: WorldState, heading: float, obstacles: np.ndarray, auv_pos: np.ndarray) -> None:
        """Move (s, beta) one step towards the best candidate.

        obstacles (M, 3): the real ones; auv_pos (n, 2): the AUV flying each slot, in slot order.
        """
        if not self.adapt or len(obstacles) == 0:
            return
        pos = self.references(world, heading, self.check_times, self.cand_s, self.cand_b)  # (C, n, J, 2)

        def shortfall(points, need):  # squared clearance shortfalls, summed per candidate
            d = surface_distance(points[..., 0], points[..., 1], obstacles)
            return np.sum(np.maximum(need - d, 0.0) ** 2, axis=tuple(range(1, d.ndim)))

        need = self.clearance_m
        viol = shortfall(pos, need + self.slot_margin_m)
        # An AUV must also have a clear straight run to its slot: otherwise an AUV still in a gap
        # (the tail of a column) is sent round the obstacle along the constraint boundary.
        lam = np.array([0.25, 0.5, 0.75])[:, None]
        run = auv_pos[None, :, None, None, :] + lam * (pos[:, :, :, None, :] - auv_pos[None, :, None, None, :])
        viol = viol + shortfall(run, need)
        q = math.pi / 2
        cost = (100.0 * viol + 1.0 * (1.0 - self.cand_s) + 3.0 * (self.cand_b / q) ** 2
                + 0.5 * (self.cand_s - self.s) ** 2 + 1.0 * ((self.cand_b - self.beta) / q) ** 2)
        best = int(np.argmin(cost))
        s_goal, b_goal = self.cand_s[best], self.cand_b[best]
        if s_goal < 1.0 and self.beta != 0.0:  # to squeeze, first turn the formation straight
            s_goal = self.s
        elif b_goal != 0.0 and self.s < 1.0:  # to rotate, first open up the formation
            b_goal = self.beta
        ds, db = self.rate_s * self.dt, self.rate_beta * self.dt
        self.s, self.beta = _step_towards(self.s, s_goal, ds), _step_towards(self.beta, b_goal, db)


def _step_towards(x: float, goal: float, step: float) -> float:
    """x moved towards goal by at most step, landing exactly on it (so s = 1, beta = 0 are reached exactly)."""
    return float(goal) if abs(goal - x) <= step else x + math.copysign(step, goal - x)
