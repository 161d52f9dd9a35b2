"""Artificial-potential-field (APF) expert for sim1.

N AUVs hold a formation behind the target, are repelled by obstacle surfaces
and by each other, and squeeze into single file where the water is narrow.
It reads the true world state (sim1 experts have precise positions, as the
paper says) and of the environment only its limits (``env.config.limits``:
v_max, w_max, dt), its action mode and its sonar model; what it knows of the
target's path is what it has seen: the trail the target has left so far.
The formation itself (items 1-3: shape, trail, assignment, squeeze) is
:class:`fisher.experts.formation.SqueezePlanner`, shared with the MPC expert
as far as the two agree; this module adds the potential field (4, 5).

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

import math
from dataclasses import dataclass, fields

import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.experts.formation import EXPERT_PAIR_SPACING_M, SqueezePlanner
from fisher.sim.batch import WorldState
from fisher.table1 import D_MIN_M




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
    Limits: v_max and w_max are the env's (``env.config.limits``, read at
    reset); ``accel_max_mps2`` (a REMUS 100's 50 N of thrust gives it at every speed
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

    d_min_m: float = D_MIN_M
    pair_spacing_m: float = EXPERT_PAIR_SPACING_M
    gain_per_s: float = 0.4
    correction_max_mps: float = 1.2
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
        lim = ec.limits  # the env's action box and control period: the one place they are read
        self.dt_s = float(lim.dt_s)
        self.v_max, self.w_max = float(lim.v_max_mps), float(lim.w_max_radps)
        # A hair under v_max, so that speed * (cos, sin) never rounds above the env's limit.
        self._v_cap = self.v_max * (1.0 - 1e-12)
        self.velocity_action = ec.sim == "sim1" and ec.action_mode == "velocity"
        w = env.world()
        self.formation = SqueezePlanner(
            d_min_m=cfg.d_min_m, pair_spacing_m=cfg.pair_spacing_m, slot_clearance_m=cfg.slot_clearance_m,
            morph_speed_mps=cfg.morph_speed_mps, lookahead_margin_s=cfg.lookahead_margin_s,
            squeeze_levels=cfg.squeeze_levels, squeeze_period_s=cfg.squeeze_period_s,
            squeeze_hysteresis_m=cfg.squeeze_hysteresis_m, heading_window_m=cfg.heading_window_m)
        self.formation.reset(w, self.dt_s, ec.sonar, float(env.layout.start_heading_rad))
        self.psi = np.array(w.auv_state[:, 2], float)
        self.speed = np.hypot(w.auv_vel_xy[:, 0], w.auv_vel_xy[:, 1])
        self._prev_slot = None
        self._prev_time = None
        self._sigma_log: list[float] = []
        self._ready = True

    # ------------------------------------------------------------- act
    def act(self, obs: np.ndarray, world: WorldState) -> np.ndarray:
        """Actions (N, 2) for the world state (see the class docstring)."""
        if not self._ready:
            raise RuntimeError("APFPolicy.act called before reset(env)")
        cfg = self.config
        p = world.auv_state[:, :2]
        n = p.shape[0]
        if n != self.formation.n:
            raise ValueError(f"world has {n} AUVs, the policy was reset for {self.formation.n}")
        vt = world.target_vel
        slot = self.formation.step(world)  # the trail, the squeeze factor, the slots (N, 2)
        self._sigma_log.append(self.formation.sigma)

        # The slots' velocity (finite difference; at the first step, the target's).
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
