"""sim2sim: plan in sim1 with particles, fly the plan in sim2 with Fossen AUVs.

The paper's procedure: an expert (APF, pursuit, ...) acts in sim1, where the
AUVs are particles without dynamics, current or sonar noise, and a waypoint
tracker makes the Fossen AUVs of sim2 follow the particles' paths.
:class:`Sim2SimPolicy` is that pair as one sim2 policy: it runs its own sim1
episode of the same scenario and seed (same layout, same target path) in
lockstep with the sim2 episode (a few steps ahead of it) and hands each AUV's
sim1 position, velocity and acceleration to a
:class:`~fisher.experts.tracker.WaypointTracker`.
"""
from __future__ import annotations

import numpy as np

from fisher.experts.tracker import WaypointTracker
from fisher.sim.env import make_env

# Configuration that sim1 copies from the sim2 env, so both see the same world
# (the vehicle, low-level, current, integrator and noise fields are sim2 only).
_SHARED_FIELDS = ("dt_s", "v_max_mps", "w_max_radps", "n_obstacles_observed", "reward", "sonar", "lost_time_s",
                  "auv_collision_distance_m", "randomize", "randomization", "n_path_points")


class Sim2SimPolicy:
    """A sim2 policy that tracks, with Fossen AUVs, what ``reference_policy`` does in sim1.

    reference_policy: any policy (``name``, ``reset(env)``, ``act(obs, world)``)
    meant for sim1 with ``sim1_action_mode`` ("velocity": the paper's particles).
    tracker: a :class:`WaypointTracker`; None builds one matched to the sim2
    env at :meth:`reset`.

    Timing.  The plan does not depend on sim2, so sim1 may run ahead.  At sim2
    step k the tracker gets p_r[k], the central difference
    (p_r[k+1] - p_r[k-1]) / 2dt as velocity and (p_r[k+1] - 2 p_r[k] + p_r[k-1]) / dt^2
    as acceleration (before the start the particles are at rest,
    p_r[-1] = p_r[0]), and, with ``preview`` (default), the same derivatives
    L = round(tau_r / dt) steps later (4 at 12.5 Hz): the turn-rate
    feed-forward leads the low-level yaw-rate loop by its time constant
    instead of lagging it (behind the APF expert, whose heading can change by
    w_max dt for a few steps and then stop, this cuts the tracking error by
    about a third).  sim1 therefore runs L + 1 steps ahead.

    If the sim1 episode ends first (a collision or a lost target there; the time
    limits are equal), the reference holds its last position and moves on with
    the (true, sim2) target's velocity, so the AUVs keep formation with the
    target instead of stopping.

    :meth:`episode_extras` gives ``tracking_error_m`` (T, N): the distance (m)
    of each sim2 AUV from its sim1 reference at each state the policy acted on
    (steps 0..T-1), ``reference_xy`` (T, N, 2), and the reference policy's own
    extras with a ``reference_`` prefix.
    """

    # Its actions fly its own sim1 plan, whatever state the sim2 AUVs are in: asked about states another
    # policy drove to, it steers back to that plan (no DAgger labeller: fisher.experts.dagger).
    follows_own_plan = True

    def __init__(self, reference_policy, tracker: WaypointTracker | None = None, sim1_action_mode: str = "velocity",
                 preview: bool = True, name: str | None = None):
        self.reference_policy = reference_policy
        self.preview = preview
        self.tracker = tracker
        self._own_tracker = tracker is None
        self.sim1_action_mode = sim1_action_mode
        self.name = name or f"sim2sim-{getattr(reference_policy, 'name', 'policy')}"
        self.sim1 = None

    def reset(self, env) -> None:
        cfg = env.config
        if cfg.sim != "sim2":
            raise ValueError(f"Sim2SimPolicy drives sim2; got a {cfg.sim} env")
        seed = env.episode_seed  # the seed of the running sim2 episode
        n = env.n_agents
        shared = {f: getattr(cfg, f) for f in _SHARED_FIELDS}
        self.sim1 = make_env(env.scenario, n, sim="sim1", seed=seed, action_mode=self.sim1_action_mode, **shared)
        obs1, _ = self.sim1.reset(seed=seed)
        world1 = self.sim1.world()
        world2 = env.world()
        if not np.allclose(world1.auv_state[:, :2], world2.auv_state[:, :2]):
            raise RuntimeError("sim1 and sim2 start the AUVs at different places; the layouts differ")
        self.reference_policy.reset(self.sim1)
        if self._own_tracker:
            self.tracker = WaypointTracker.for_env(env)
        if hasattr(self.tracker, "check_env"):  # a tracker trained for one vehicle and dt (the RL one) says so
            self.tracker.check_env(env)
        self.tracker.reset(n, world2.auv_state[:, 2])
        self._dt = cfg.dt_s
        # The turn-rate feed-forward looks one yaw-loop time constant ahead.
        self._lead = int(round(cfg.lowlevel.tau_r_s / cfg.dt_s)) if self.preview else 0
        self._obs1, self._world1 = np.stack([obs1[a] for a in self.sim1.possible_agents]), world1
        self._refs = [world1.auv_state[:, :2].copy()]
        self._errors: list[np.ndarray] = []

    def _step_sim1(self, target_vel) -> None:
        """Append the next reference position: sim1's, or the last one moved with the target."""
        sim1 = self.sim1
        if sim1.agents:
            act = np.asarray(self.reference_policy.act(self._obs1, self._world1), dtype=float)
            obs1, _, _, _, _ = sim1.step({a: act[i] for i, a in enumerate(sim1.possible_agents)})
            self._obs1 = np.stack([obs1[a] for a in sim1.possible_agents])
            self._world1 = sim1.world()
            self._refs.append(self._world1.auv_state[:, :2].copy())
        else:
            self._refs.append(self._refs[-1] + self._dt * np.asarray(target_vel, float))

    def act(self, obs, world) -> np.ndarray:
        """sim2 commands (N, 2) [v_des, w_des] for the sim2 world state at step k = world.step."""
        k = int(world.step)
        if k != len(self._errors):
            raise RuntimeError(f"Sim2SimPolicy must act once per step from reset; expected step "
                               f"{len(self._errors)}, got {k}")
        while len(self._refs) < k + self._lead + 2:  # sim1 runs lead + 1 steps ahead
            self._step_sim1(world.target_vel)
        v_ref, a_ref = self._derivatives(k)
        v_lead, a_lead = self._derivatives(k + self._lead) if self._lead else (None, None)
        self._errors.append(np.hypot(*(world.auv_state[:, :2] - self._refs[k]).T))
        return self.tracker.act(world.auv_state, world.auv_vel_xy, self._refs[k], v_ref, a_ref, v_lead, a_lead)

    def _derivatives(self, j: int):
        """Central-difference velocity and acceleration (N, 2) of the reference at step j."""
        refs, dt = self._refs, self._dt
        p_prev, p_now, p_next = refs[max(j - 1, 0)], refs[j], refs[j + 1]
        return (p_next - p_prev) / (2.0 * dt), (p_next - 2.0 * p_now + p_prev) / (dt * dt)

    def episode_extras(self) -> dict:
        n = len(self._refs[0]) if self.sim1 is not None else 0
        T = len(self._errors)
        extras = {"tracking_error_m": np.array(self._errors).reshape(T, n),
                  "reference_xy": np.array(self._refs[:T]).reshape(T, n, 2)}
        # The reference policy's own record (e.g. the APF squeeze factor), of its sim1 episode.
        if hasattr(self.reference_policy, "episode_extras"):
            extras.update({f"reference_{k}": v for k, v in self.reference_policy.episode_extras().items()})
        return extras
