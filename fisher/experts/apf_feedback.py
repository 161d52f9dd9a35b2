"""The APF expert as a state-feedback controller for sim2: each step's command from the state it is given.

The sim2sim APF (:class:`fisher.experts.sim2sim.Sim2SimPolicy`) flies a sim1 plan of its own, so asked
about a state another policy drove to, it steers back to that plan.  This policy computes the same
potential field on the AUVs' true positions instead, every step afresh:

1. The field (formation slot, obstacles, other AUVs) gives the desired velocity over ground, v_field.
2. The next step's reference velocity v_ref starts from the AUV's own: its course over ground (its
   heading while slower than ``rest_speed_mps``) turns towards v_field's at the rate
   course error / ``turn_time_s`` (at most w_max), its speed goes towards |v_field| cos(course error)
   by at most the APF's ``accel_max_mps2`` dt, and not below the tracker's slowest design speed
   (0.3 m/s) while the field asks it to move: a vehicle turns only under way.  A proportional turn,
   not the APF unicycle's full-rate one: away from the course the APF itself would fly, the
   unicycle's turn rate sits at the limit until the heading is within w_max dt (4.6 degrees), and
   labels from it are bang-bang.
3. The LQR waypoint tracker turns that into (v_des, w_des) for the Fossen AUV: reference position the
   AUV's own (no position error), velocity v_ref, acceleration (v_ref - v_now) / dt, so its
   feed-forward is the turn and speed change asked for and its feedback the heading and
   body-velocity errors.

The formation (trail, squeeze) is the APF's own and keeps its memory over the episode.  The slots go
to the AUVs again whenever another assignment saves more than ``reassign_saving_m2`` of the total squared
distance (as :func:`fisher.experts.formation.assign_slots` measures it).  The APF assigns them once, at
reset, which holds for its own episode, but an AUV that another policy flew to a different slot would
be labelled to cross the formation to its old one, through the other AUVs.  In the APF's own flight
the AUVs stay close to their slots and no swap saves that much.  Used as a DAgger labeller
(:mod:`fisher.experts.dagger`), its labels say where the APF would go from each visited state,
including its pace behind the target.
"""
from __future__ import annotations

import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.experts.apf import APFConfig, APFPolicy
from fisher.experts.formation import assign_slots
from fisher.experts.tracker import WaypointTracker
from fisher.sim.batch import WorldState


class _FieldAPF(APFPolicy):
    """The APF with its unicycle left out: ``act`` gives the field's desired velocity (N, 2)."""

    def _unicycle(self, v_des: np.ndarray) -> np.ndarray:
        return v_des

    @property
    def last_slots(self) -> np.ndarray | None:
        """(N, 2) the slots the last ``act`` pulled towards (row i AUV i's), None before the first."""
        return self._prev_slot

    def permute_slots(self, perm: np.ndarray) -> None:
        """AUV i takes the slot of row perm[i], its place along the squeeze and its feed-forward too."""
        f = self.formation
        f.b_tab, f.l_tab = f.b_tab[:, perm], f.l_tab[:, perm]
        if self._prev_slot is not None:
            self._prev_slot = self._prev_slot[perm]


class APFFeedbackPolicy:
    """``reset(env)`` on a sim2 env, then ``act(obs, world) -> (N, 2)`` [v_des_mps, w_des_radps]
    from the true world state (obs unused).  ``rest_speed_mps``: below this speed over ground the
    course is noise and the heading stands for it.  ``turn_time_s``: the time constant of the turn
    towards the field's course (module docstring, 2).  ``reassign_saving_m2``: the slots are assigned
    again when that saves more than this much of the summed squared distances, m^2 (module docstring)."""

    name = "apf-feedback"

    def __init__(self, config: APFConfig = APFConfig(), rest_speed_mps: float = 0.2, turn_time_s: float = 1.0,
                 reassign_saving_m2: float = 100.0):
        if not isinstance(config, APFConfig):
            raise TypeError(f"config must be an APFConfig, got {type(config).__name__}")
        if not 0.0 < rest_speed_mps < 2.0:
            raise ValueError(f"rest_speed_mps must be in (0, 2) m/s, got {rest_speed_mps}")
        if not 0.0 < turn_time_s <= 30.0:
            raise ValueError(f"turn_time_s must be in (0, 30] s, got {turn_time_s}")
        if not 0.0 <= reassign_saving_m2 <= 1e6:
            raise ValueError(f"reassign_saving_m2 must be in [0, 1e6] m^2, got {reassign_saving_m2}")
        self.apf = _FieldAPF(config)
        self.rest_speed_mps, self.turn_time_s = float(rest_speed_mps), float(turn_time_s)
        self.reassign_saving_m2 = float(reassign_saving_m2)
        self.reassignments = 0
        self.tracker: WaypointTracker | None = None

    def reset(self, env) -> None:
        if env.config.sim != "sim2":
            raise ValueError(f"APFFeedbackPolicy drives sim2 (Fossen AUVs); got a {env.config.sim} env")
        self.apf.reset(env)
        lim = env.config.limits
        self.dt_s, self.w_max = float(lim.dt_s), float(lim.w_max_radps)
        self.tracker = WaypointTracker.for_env(env)
        world = env.world()
        self.tracker.reset(env.n_agents, world.auv_state[:, 2])
        self.reassignments = 0

    def _reassign(self, p: np.ndarray) -> None:
        """Give the slots of the last step to the AUVs at ``p`` (N, 2) anew where that is shorter."""
        slots = self.apf.last_slots
        perm = assign_slots(p, slots)
        now, best = ((p - slots) ** 2).sum(), ((p - slots[perm]) ** 2).sum()
        if best < now - self.reassign_saving_m2:
            self.apf.permute_slots(perm)
            self.reassignments += 1

    def act(self, obs, world: WorldState) -> np.ndarray:
        """Commands (N, 2) [v_des_mps, w_des_radps] inside the action box."""
        if self.tracker is None:
            raise RuntimeError("APFFeedbackPolicy.act called before reset(env)")
        vel = np.asarray(world.auv_vel_xy, float)
        speed = np.hypot(vel[:, 0], vel[:, 1])
        heading = np.asarray(world.auv_state[:, 2], float)
        course = np.where(speed > self.rest_speed_mps, np.arctan2(vel[:, 1], vel[:, 0]), heading)
        p = np.asarray(world.auv_state[:, :2], float)
        if self.apf.last_slots is not None:
            self._reassign(p)
        v_field = self.apf.act(obs, world)
        sp_field = np.hypot(v_field[:, 0], v_field[:, 1])
        err = np.where(sp_field > 1e-9, wrap_angle(np.arctan2(v_field[:, 1], v_field[:, 0]) - course), 0.0)
        dt, cfg = self.dt_s, self.apf.config
        # as the APF's unicycle: an AUV asked to (nearly) wait turns only as much as it is asked to move
        w_lim = self.w_max * np.minimum(sp_field / cfg.turn_speed_mps, 1.0)
        turn = np.clip(err / self.turn_time_s, -w_lim, w_lim)
        goal = sp_field * np.maximum(np.cos(err), 0.0)
        # A Fossen AUV turns only under way, and a reference at rest carries no course for the tracker
        # to turn to: an AUV asked to move turns at no less than the tracker's slowest design speed
        # (at 0 m/s it would wait, turned away from the field, for ever).
        goal = np.where(sp_field > cfg.turn_speed_mps, np.maximum(goal, self.tracker.config.speeds_mps[0]), goal)
        da = cfg.accel_max_mps2 * dt
        new_speed = np.clip(goal, np.maximum(speed - da, 0.0), np.minimum(speed + da, self.apf.v_max))
        new_course = course + turn * dt
        v_ref = new_speed[:, None] * np.stack([np.cos(new_course), np.sin(new_course)], axis=1)
        return self.tracker.act(world.auv_state, vel, p, v_ref, (v_ref - vel) / dt)

    def episode_extras(self) -> dict[str, np.ndarray]:
        """The APF's squeeze factor per step (``apf_squeeze`` (T,)) and ``slot_reassignments`` (1,), how
        often the slots went to the AUVs anew."""
        return dict(self.apf.episode_extras(), slot_reassignments=np.array([self.reassignments]))
