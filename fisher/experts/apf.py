"""Artificial-potential-field (APF) expert for sim1.

N AUVs hold a formation behind the target, are repelled by obstacle surfaces
and by each other, and squeeze into single file where the water is narrow.
It reads the true world state (sim1 experts have precise positions, as the
paper says) and of the environment only its limits (v_max, w_max, dt), its
action mode and its sonar model; what it knows of the target's path is what it
has seen: the trail the target has left so far.

How the pieces fit, top to bottom:

1. Track frame.  A formation slot is a pair (b, l): the slot sits l metres
   to the left of an anchor on the target's observed trail about b metres
   (straight line) behind the target, l measured across the chord from the
   anchor to the target.  That chord is the target's heading smoothed over the
   last b metres, so the formation does not spin with wiggles of the path,
   and a slot stays sqrt(b^2 + l^2) from the target however the path bends.
   On a straight path this is the target's heading frame; on a curve the
   formation bends with the path instead of swinging a rigid shape across it,
   so the rear AUVs go where the target has been -- water known to be
   passable -- rather than along a straight tangent.
2. Shape.  A regular N-gon whose front edge faces the target at ``d_min_m``
   (a segment across the track for N = 2, a triangle for 3, a square for 4),
   scaled so its algebraic connectivity equals that of N AUVs all
   ``pair_spacing_m`` apart: N a(14.02 m) = 100.1 / 150.2 / 200.2 for
   N = 2 / 3 / 4, the paper's expert values.  This gives side 14.02 m for
   N = 2 and 3 and 11.80 m for the square.  The nearest AUVs (the front edge)
   sit d_min from the target.  Slots go to AUVs by a minimum total squared
   distance assignment at reset (CAPT: synchronised straight-line moves to
   such slots never bring two AUVs closer than they start or end).
3. Local minima.  A rigid formation beside an obstacle puts a slot in the
   danger zone, where attraction into it and repulsion out of it balance: the
   classic APF trap.  In scenarios 3 and 4 the gap between the obstacles at
   (0, +-18 m), radius 8 m, leaves a corridor |y| < 2 m wide at x = 0 for a
   surface distance > 8 m: no side-by-side formation fits.  So the formation
   morphs.  A squeeze factor sigma in [0, 1] takes every slot from its
   nominal place (sigma = 1) to a single-file column on the trail (sigma = 0;
   the lead d_min behind the target, the spacing scaled to the same
   connectivity: 14.02 / 8.83 / 6.47 m for N = 2 / 3 / 4).  The shapes in
   between are blends of the two, each refitted to the same d_min and
   connectivity (:func:`fit_shape`), and paced so that equal steps of sigma
   move the farthest-moving slot equally far.  The column runs exactly where
   the target has gone, so it threads any gap the target threads.
   sigma changes only so fast that no slot moves faster than
   ``morph_speed_mps`` relative to the target (slower than the target, so an
   AUV falling back along the column slows down but never turns round): a
   full morph takes 31.5 / 22.0 / 18.8 s for N = 2 / 3 / 4.  So sigma is
   chosen ahead of time: every ``squeeze_period_s``, the largest of
   ``squeeze_levels`` candidates for which every slot, carried forward with
   the target (along the trail, then straight on) over a full morph plus
   ``lookahead_margin_s``, keeps ``slot_clearance_m`` from every obstacle
   surface (a wider shape than the present one by a margin more); where no
   candidate does, the largest with the best clearance.  With that foresight
   the formation is usually in single file long before a narrow passage.
4. Velocity.  The slot's own velocity (finite difference: the target's motion
   along the trail plus the morph) is fed forward, plus a saturated P term
   toward the slot.  Obstacles push out along their surface normal and, within
   ``obstacle_influence_m``, the part of the velocity pointing into them is
   removed (all of it at ``obstacle_keep_m``): a head-on approach turns into
   sliding along the surface, a tangential field that cannot stall.  AUVs
   closer than ``auv_separation_m`` push each other apart.
5. Feasibility.  Every AUV's output passes through an internal unicycle: its
   heading turns at most w_max dt per step, its speed changes at most
   ``accel_max_mps2`` dt per step and stays in [0, v_max], and the output is
   speed * (cos psi, sin psi).  A Fossen AUV can therefore follow the
   reference (that is the sim2 tracker's job).  In a "unicycle"-mode env the
   same reference unicycle gives the action (v, w) directly (open loop on its
   own heading, which in sim1 is the vehicle's).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment

from fisher.dynamics.angles import wrap_angle
from fisher.sim.batch import WorldState
from fisher.sim.connectivity import algebraic_connectivity
from fisher.sim.sonar import SonarParams, pairwise_snr_db




@dataclass(frozen=True)
class APFConfig:
    """Parameters of :class:`APFPolicy` (SI units in the names).

    Formation: ``d_min_m`` from the target to the front edge (Table I's d_min);
    ``pair_spacing_m`` sets the connectivity the formation (and the column) is
    scaled to, that of N AUVs all this far apart (14.02 m: lambda = 50.05 N,
    the paper's expert values).
    Attraction: ``gain_per_s`` on the slot error, saturated at
    ``correction_max_mps`` (at the target's 1.2 m/s an AUV can stop to let its
    slot catch up, or catch up at v_max, but is never asked to back up).
    Limits (the env's win where tighter): ``v_max_mps``, ``w_max_radps``,
    ``accel_max_mps2`` (a REMUS 100's 50 N of thrust gives it at every speed
    up to about 2.2 m/s, above which drag leaves less); below a desired speed of ``turn_speed_mps`` the
    turn rate shrinks in proportion, so a nearly stopped AUV does not spin.
    Obstacles: repulsion starts ``obstacle_influence_m`` from the surface and
    is full at ``obstacle_keep_m``, above the 8 m danger distance;
    ``obstacle_push_mps`` is the outward push at full strength.  AUVs push
    each other apart with up to ``auv_push_mps`` inside ``auv_separation_m``.
    Squeeze (the way out of local minima, module docstring item 3):
    ``slot_clearance_m`` the surface clearance a slot must keep;
    ``morph_speed_mps`` the fastest a slot moves relative to the target while
    the formation squeezes or expands; ``lookahead_margin_s`` how much further
    than one full morph the check looks ahead; ``squeeze_levels`` candidate
    sigmas, evenly spaced in [0, 1], re-chosen every ``squeeze_period_s``; a
    wider shape than the present one must clear by ``squeeze_hysteresis_m`` more.
    ``heading_window_m``: chord length of the target's smoothed heading, used
    to extrapolate its track.
    """

    d_min_m: float = 12.0
    pair_spacing_m: float = 14.02
    gain_per_s: float = 0.4
    correction_max_mps: float = 1.2
    v_max_mps: float = 2.4
    w_max_radps: float = 1.0
    accel_max_mps2: float = 0.5
    turn_speed_mps: float = 0.3
    obstacle_influence_m: float = 11.0
    obstacle_keep_m: float = 9.0
    obstacle_push_mps: float = 1.0
    auv_separation_m: float = 5.0
    auv_push_mps: float = 1.0
    slot_clearance_m: float = 10.0
    morph_speed_mps: float = 0.6
    lookahead_margin_s: float = 4.0
    squeeze_levels: int = 5
    squeeze_period_s: float = 0.4
    squeeze_hysteresis_m: float = 1.0
    heading_window_m: float = 3.0

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "squeeze_levels":
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
                    raise ValueError(f"APFConfig.squeeze_levels must be an integer >= 2, got {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v):
                raise ValueError(f"APFConfig.{f.name} must be a finite number, got {v!r}")
            # These may be 0 (that term off); everything else scales a motion or a shape.
            if f.name in ("slot_clearance_m", "lookahead_margin_s", "obstacle_push_mps", "auv_push_mps",
                          "auv_separation_m", "obstacle_keep_m", "squeeze_hysteresis_m"):
                if v < 0:
                    raise ValueError(f"APFConfig.{f.name} must be >= 0, got {v!r}")
            elif v <= 0:
                raise ValueError(f"APFConfig.{f.name} must be > 0, got {v!r}")
        if self.obstacle_keep_m >= self.obstacle_influence_m:
            raise ValueError(f"APFConfig.obstacle_keep_m ({self.obstacle_keep_m}) must be < "
                             f"obstacle_influence_m ({self.obstacle_influence_m})")


# ----------------------------------------------------------------- formation

# Shapes along the squeeze are fitted at this many sigmas and interpolated between.
_SQUEEZE_GRID = 21


def fit_shape(b, l, d_min_m: float, lambda_target: float,
              sonar: SonarParams = SonarParams()) -> tuple[np.ndarray, np.ndarray]:
    """Fit a formation shape to the two figures the expert must hold.

    (b (N,), l (N,)) in metres behind / left of the target is scaled about its
    centroid until its algebraic connectivity is ``lambda_target`` (lambda falls
    monotonically as every distance grows, so the scale is unique), then slid
    along the track until its nearest slot is ``d_min_m`` from the target (or
    level with the target, if the shape is wider than that).  Returns (b, l).
    """
    p = np.stack([np.asarray(b, float), np.asarray(l, float)], axis=1)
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
def _squeeze_table(n: int, d_min_m: float, pair_spacing_m: float, sonar: SonarParams, n_grid: int):
    """Shapes along the squeeze at sigma = linspace(0, 1, n_grid), cached per formation:
    (b (S, N), l (S, N)), row 0 the column, row S-1 the nominal polygon."""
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


def formation_slots(n: int, d_min_m: float = 12.0, pair_spacing_m: float = 14.02,
                    sonar: SonarParams = SonarParams()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nominal slots of N AUVs and their column places.

    Returns (b (N,), l (N,), b_column (N,)): metres behind and left of the
    target for the regular N-gon whose front edge faces the target at d_min_m,
    with algebraic connectivity N a(pair_spacing_m); and where each slot goes in
    the single-file column of the same connectivity (l = 0).
    """
    b_tab, l_tab = _squeeze_table(int(n), float(d_min_m), float(pair_spacing_m), sonar, 2)
    return b_tab[1].copy(), l_tab[1].copy(), b_tab[0].copy()


class _Trail:
    """The target's observed track: a polyline parameterised by arc length.

    At reset it is seeded with a straight line behind the target (where it
    came from, as far as anyone can tell); each step appends the target's
    position.  :meth:`points` interpolates it at arc lengths and carries on
    straight along the smoothed heading (``hx``, ``hy``: the unit chord over
    the last ``window_m`` metres) beyond the target.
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
        return float(self.s[self.n - 1])

    def append(self, pos) -> None:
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

    def points(self, s_q):
        """Trail points (px (K,), py (K,)) at arc lengths s_q (K,), metres."""
        n = self.n
        S = self.s[:n]
        end = S[-1]
        px = np.interp(s_q, S, self.x[:n])
        py = np.interp(s_q, S, self.y[:n])
        ahead = s_q - end
        if ahead.max() > 0.0:  # np.interp holds the end value; go on straight from there
            ahead = np.maximum(ahead, 0.0)
            px = px + ahead * self.hx
            py = py + ahead * self.hy
        return px, py


# -------------------------------------------------------------------- policy


class APFPolicy:
    """The APF expert (module docstring): ``reset(env)``, then
    ``act(obs (N, D), world) -> (N, 2)`` world-frame velocities (m/s, norm <=
    v_max) in sim1 "velocity" mode, or (v_mps, w_radps) in "unicycle" mode.
    ``obs`` is unused.  ``episode_extras()`` gives the squeeze factor per step.
    """

    name = "apf"

    def __init__(self, config: APFConfig = APFConfig()):
        if not isinstance(config, APFConfig):
            raise TypeError(f"config must be an APFConfig, got {type(config).__name__}")
        self.config = config
        self._ready = False

    # ------------------------------------------------------------- reset
    def reset(self, env) -> None:
        cfg, ec = self.config, env.config
        self.dt_s = float(ec.dt_s)
        self.v_max = min(cfg.v_max_mps, ec.v_max_mps)
        self.w_max = min(cfg.w_max_radps, ec.w_max_radps)
        # A hair under v_max, so that speed * (cos, sin) never rounds above the env's limit.
        self._v_cap = self.v_max * (1.0 - 1e-12)
        self.velocity_action = ec.sim == "sim1" and ec.action_mode == "velocity"
        w = env.world()
        n = w.auv_state.shape[0]
        b_tab, l_tab = _squeeze_table(n, float(cfg.d_min_m), float(cfg.pair_spacing_m), ec.sonar,
                                      _SQUEEZE_GRID)
        b_nom, l_nom = b_tab[-1], l_tab[-1]

        vt = np.asarray(w.target_vel, float)
        sp = math.hypot(vt[0], vt[1])
        th = math.atan2(vt[1], vt[0]) if sp > 1e-6 else float(env.layout.start_heading_rad)
        # Enough straight trail behind the start for the rearmost slot and its anchor correction.
        self._trail = _Trail(w.target_pos, (math.cos(th), math.sin(th)),
                             back_m=2.0 * b_tab.max() + cfg.heading_window_m + 10.0,
                             window_m=cfg.heading_window_m)

        # Slot k to AUV i by minimum total squared distance: if all AUVs moved to their
        # slots on straight lines in the same time, no two would come closer than they
        # start or end (Turpin et al., CAPT, 2014), and no AUV is sent the long way round
        # past another.
        slot_xy = np.stack(self._slot_xy(self._trail.end_s - b_nom, b_nom, l_nom, w.target_pos), axis=1)
        cost = ((w.auv_state[:, None, :2] - slot_xy[None]) ** 2).sum(axis=-1)
        _, col = linear_sum_assignment(cost)
        self._b_tab, self._l_tab = b_tab[:, col], l_tab[:, col]  # (S, N): AUV i's slot along the squeeze

        # Squeeze: sigma moves every slot at most morph_speed_mps relative to the target;
        # the check looks one full morph (plus a margin) ahead, in steps of about 3 s.
        per_sigma = np.hypot(np.diff(b_tab, axis=0), np.diff(l_tab, axis=0)).max() * (_SQUEEZE_GRID - 1)
        self.sigma_rate_per_s = cfg.morph_speed_mps / max(per_sigma, 1e-9)
        self.lookahead_s = 1.0 / self.sigma_rate_per_s + cfg.lookahead_margin_s
        self.levels = np.linspace(0.0, 1.0, cfg.squeeze_levels)
        self.taus = np.linspace(0.0, self.lookahead_s, int(math.ceil(self.lookahead_s / 3.0)) + 1)
        self.psi = np.array(w.auv_state[:, 2], float)
        self.speed = np.hypot(w.auv_vel_xy[:, 0], w.auv_vel_xy[:, 1])
        self.sigma = 1.0  # then the widest shape the water allows, without hysteresis
        self.sigma = self._goal = self._squeeze_target(w, sp)
        self._check_every = max(1, int(round(cfg.squeeze_period_s / self.dt_s)))
        self._until_check = self._check_every
        self._prev_slot = None
        self._prev_time = None
        self._sigma_log: list[float] = []
        self._ready = True

    # --------------------------------------------------------- squeeze
    def _slot_xy(self, s_anchor, b, l, target_xy=None):
        """World positions (x (K,), y (K,)) of slots (b, l) whose target sits at
        trail arc length s_anchor + b (K,): the present target (at ``target_xy``,
        if given), or its predicted place.

        The anchor is the trail point about b metres (straight line) behind that
        target position, the lateral offset l is taken across the chord from the
        anchor to it.  The chord is the target's heading smoothed over the last
        b metres, and it keeps a front slot sqrt(b^2 + l^2) = d_min from the
        target even where the path weaves and the trail's own normal would swing
        the slot about.
        """
        k = len(s_anchor)
        if target_xy is None:
            px, py = self._trail.points(np.concatenate([s_anchor, s_anchor + b]))
            tx, ty = px[k:], py[k:]
        else:  # the present target: the end of the trail, no need to look it up
            px, py = self._trail.points(s_anchor)
            tx, ty = target_xy[0], target_xy[1]
        # On a bend the chord is shorter than the arc: move the anchor back by the
        # difference (one fixed-point step; the chord grows about 1:1 with the arc).
        chord = np.hypot(tx - px[:k], ty - py[:k])
        ax, ay = self._trail.points(s_anchor - (b - chord))
        ux, uy = tx - ax, ty - ay
        un = np.hypot(ux, uy)
        if un.min() < 0.5:  # a slot level with the target: no chord, use the target's heading
            short = un < 0.5
            ux, uy = np.where(short, self._trail.hx, ux), np.where(short, self._trail.hy, uy)
            un = np.where(short, 1.0, un)
        return ax - l * uy / un, ay + l * ux / un

    def _slot_bl(self, sigma):
        """(b, l) per AUV for squeeze factor(s) sigma: scalar -> (N,), (G,) -> (G, N)."""
        x = np.asarray(sigma, float) * (_SQUEEZE_GRID - 1)
        i = np.minimum(x.astype(int), _SQUEEZE_GRID - 2)
        f = (x - i)[..., None]
        return ((1.0 - f) * self._b_tab[i] + f * self._b_tab[i + 1],
                (1.0 - f) * self._l_tab[i] + f * self._l_tab[i + 1])

    def _squeeze_target(self, world: WorldState, target_speed: float) -> float:
        """Largest candidate sigma whose slots, carried forward over the lookahead,
        keep slot_clearance_m from every obstacle surface (else the largest with the
        best clearance)."""
        obst = world.obstacles
        if len(obst) == 0 or self.config.slot_clearance_m == 0:
            return 1.0
        b, l = self._slot_bl(self.levels)  # (G, N)
        # The target moves on along its trail (straight on past its present position).
        s_tgt = self._trail.end_s + target_speed * self.taus  # (J,)
        shape = b.shape + self.taus.shape
        bb = np.broadcast_to(b[..., None], shape).ravel()
        x, y = self._slot_xy((s_tgt - b[..., None]).ravel(), bb, np.broadcast_to(l[..., None], shape).ravel())
        d = np.hypot(x[:, None] - obst[:, 0], y[:, None] - obst[:, 1]) - obst[:, 2]
        score = d.reshape(len(self.levels), -1).min(axis=1)  # (G,)
        need = min(self.config.slot_clearance_m, score.max())
        # Hysteresis: opening wider than now needs a margin more, or sigma would chatter
        # between two levels whose clearance sits at the threshold.
        need = need + np.where(self.levels > self.sigma + 1e-9, self.config.squeeze_hysteresis_m, 0.0)
        ok = np.flatnonzero(score >= need - 1e-9)
        return float(self.levels[ok.max()]) if len(ok) else 0.0

    # ------------------------------------------------------------- act
    def act(self, obs: np.ndarray, world: WorldState) -> np.ndarray:
        """Actions (N, 2) for the world state (see the class docstring)."""
        if not self._ready:
            raise RuntimeError("APFPolicy.act called before reset(env)")
        cfg = self.config
        p = world.auv_state[:, :2]
        n = p.shape[0]
        if n != self._b_tab.shape[1]:
            raise ValueError(f"world has {n} AUVs, the policy was reset for {self._b_tab.shape[1]}")
        self._trail.append(world.target_pos)
        vt = world.target_vel
        target_speed = math.hypot(vt[0], vt[1])

        # Squeeze factor: toward the safe candidate at the rate limit.  The candidate is
        # re-chosen every squeeze_period_s: it looks a whole morph ahead, finer is pointless.
        self._until_check -= 1
        if self._until_check <= 0:
            self._goal = self._squeeze_target(world, target_speed)
            self._until_check = self._check_every
        goal = self._goal
        step = self.sigma_rate_per_s * self.dt_s
        self.sigma += min(max(goal - self.sigma, -step), step)
        self._sigma_log.append(self.sigma)

        # Slots in the world and their velocity (finite difference; at the first step, the target's).
        b, l = self._slot_bl(self.sigma)
        slot = np.stack(self._slot_xy(self._trail.end_s - b, b, l, world.target_pos), axis=1)
        dt = None if self._prev_time is None else world.time_s - self._prev_time
        if dt is None or dt <= 0:  # no history yet: the slots move with the target
            ff = np.broadcast_to(np.asarray(vt, float), slot.shape)
        else:
            ff = (slot - self._prev_slot) / dt
        self._prev_slot, self._prev_time = slot, world.time_s

        # Attraction: feed-forward plus a saturated pull to the slot.
        corr = cfg.gain_per_s * (slot - p)
        cn = np.hypot(corr[:, 0], corr[:, 1])
        corr *= np.minimum(1.0, cfg.correction_max_mps / np.maximum(cn, 1e-12))[:, None]
        v = ff + corr

        # Obstacles: remove the inward velocity, push outward (weight 0 at the influence
        # distance, 1 at the keep distance and closer).
        obst = world.obstacles
        if len(obst):
            rel = p[:, None, :] - obst[None, :, :2]  # (N, M, 2)
            dc = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-9)
            nrm = rel / dc[..., None]
            wgt = np.minimum(np.maximum((cfg.obstacle_influence_m - (dc - obst[None, :, 2]))
                                        / (cfg.obstacle_influence_m - cfg.obstacle_keep_m), 0.0), 1.0)
            inward = np.minimum(v[:, None, 0] * nrm[..., 0] + v[:, None, 1] * nrm[..., 1], 0.0)
            v = v + ((cfg.obstacle_push_mps * wgt * wgt - wgt * inward)[..., None] * nrm).sum(axis=1)

        # Other AUVs: push apart inside the separation distance.
        if cfg.auv_separation_m > 0:
            rel = p[:, None, :] - p[None, :, :]
            d = np.hypot(rel[..., 0], rel[..., 1])
            np.fill_diagonal(d, np.inf)
            mag = cfg.auv_push_mps * np.maximum(1.0 - d / cfg.auv_separation_m, 0.0)
            v = v + ((mag / np.maximum(d, 1e-9))[..., None] * rel).sum(axis=1)

        return self._unicycle(v)

    def _unicycle(self, v_des: np.ndarray) -> np.ndarray:
        """Turn the desired velocities (N, 2) into a feasible reference: heading change
        <= w_max dt, speed change <= accel_max dt, speed in [0, v_max]."""
        dt = self.dt_s
        sp = np.hypot(v_des[:, 0], v_des[:, 1])
        psi_des = np.where(sp > 1e-9, np.arctan2(v_des[:, 1], v_des[:, 0]), self.psi)
        err = wrap_angle(psi_des - self.psi)
        # The direction of a near-zero velocity is noise (an AUV waiting for its slot):
        # below turn_speed_mps the turn rate shrinks with the desired speed.
        w_lim = self.w_max * dt * np.minimum(sp / self.config.turn_speed_mps, 1.0)
        dpsi = np.minimum(np.maximum(err, -w_lim), w_lim)  # (np.clip costs more on small arrays)
        self.psi = wrap_angle(self.psi + dpsi)
        # Go only as fast as the desired velocity projects on the new heading: slow in sharp turns.
        goal = sp * np.maximum(np.cos(err - dpsi), 0.0)
        da = self.config.accel_max_mps2 * dt
        self.speed = np.maximum(np.minimum(np.minimum(goal, self.speed + da), self._v_cap),
                                np.maximum(self.speed - da, 0.0))
        out = np.empty((len(sp), 2))
        if self.velocity_action:
            out[:, 0] = self.speed * np.cos(self.psi)
            out[:, 1] = self.speed * np.sin(self.psi)
        else:
            out[:, 0] = self.speed
            out[:, 1] = dpsi / dt
        return out

    def episode_extras(self) -> dict[str, np.ndarray]:
        """``apf_squeeze`` (T,): the squeeze factor sigma used at each step (1 formation, 0 column)."""
        return {"apf_squeeze": np.asarray(self._sigma_log, float)}
