"""A control-barrier-function (CBF) safety filter: any policy's actions, kept out of the danger zone.

Not in the paper.  The filter changes a policy's commanded (v_des, w_des) as little as it can
so that every AUV stays ``keep_m`` from every obstacle's surface (the danger zone of the
metrics is 8 m).  Per AUV, in the style of the unicycle CBF-QP of Ames et al. (2019):

* a point ``lookahead_m`` ahead of the AUV, q = p + l (cos psi, sin psi), whose velocity the
  commands set directly: q' = G(psi) u + c, G = [[cos psi, -l sin psi], [sin psi, l cos psi]],
  u = (v, w), c the ocean current (m/s);
* per obstacle j (centre c_j, radius r_j) the barrier h_j = |q - c_j| - r_j - keep_m - l, so
  h_j >= 0 keeps p itself keep_m from the surface (|p - c_j| >= |q - c_j| - l);
* the condition dh_j/dt >= -alpha h_j, linear in u: n_j . (G u + c) >= -alpha h_j with n_j the
  unit vector from c_j to q;
* per other AUV k the barrier h_k = |q - q_k| - separation_m on the two look-ahead points,
  with AUV k taken to go on at its present over-ground velocity v_k (each AUV filters itself
  only, so both of a pair keep the gap: n_k . (G u + c - v_k) >= -alpha h_k);
* u = argmin ((v - v_ref)/v_range)^2 + ((w - w_ref)/w_range)^2 over the action box and those
  half-planes: a 2-D quadratic programme solved exactly by enumerating its candidate optima.
  If the half-planes and the box have no common point, the point of the box that violates the
  worst of them least.

That the filter changes each AUV's action alone is what lets it wrap a decentralised policy.
The model is kinematic: the AUV's sway and the low-level controller's lag are not in G, which
is why ``keep_m`` has a margin over 8 m and alpha is small (the approach speed allowed near
the boundary, alpha h, is then small, and the lag has little to overshoot with).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from fisher.protocol import observe_applied


@dataclass(frozen=True)
class SafetyFilterConfig:
    """keep_m: distance (m) from each obstacle's surface the AUVs keep (> 0; the danger zone is
    8 m); separation_m: distance (m, > 0) between the look-ahead points of two AUVs (they have
    collided at 1 m); lookahead_m: the controlled point's distance ahead of the AUV (m, > 0);
    rate_per_s: the barrier's decay rate alpha (1/s, > 0); influence_m: barriers that exceed
    this (m, > 0) are left out, as their condition cannot bind at the AUVs' speeds."""

    keep_m: float = 8.5
    separation_m: float = 3.0
    lookahead_m: float = 0.5
    rate_per_s: float = 0.3
    influence_m: float = 30.0

    def __post_init__(self):
        for name in ("keep_m", "separation_m", "lookahead_m", "rate_per_s", "influence_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value) or value <= 0:
                raise ValueError(f"SafetyFilterConfig.{name} must be a finite number > 0, got {value!r}")


def _look_ahead(auv_state: np.ndarray, ahead: float):
    """Each AUV's look-ahead point q (N, 2) m and G (N, 2, 2), q' = G u + current for u = (v, w)."""
    psi = auv_state[:, 2]
    c, s = np.cos(psi), np.sin(psi)
    q = auv_state[:, :2] + ahead * np.stack([c, s], axis=1)
    return q, np.stack([np.stack([c, -ahead * s], axis=1), np.stack([s, ahead * c], axis=1)], axis=1)


def _away(q: np.ndarray, points: np.ndarray):
    """Distance (N, M) m and unit vector (N, M, 2) from each of ``points`` (M, 2) to each q (N, 2)."""
    rel = q[:, None, :] - points[None, :, :]
    dist = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-9)
    return dist, rel / dist[..., None]


def barrier_rows(auv_state: np.ndarray, obstacles: np.ndarray, current_xy, config: SafetyFilterConfig):
    """The CBF half-planes of each AUV: A (N, M, 2), b (N, M) with A u >= b required, and h (N, M) m.

    auv_state (N, 6) [x_m, y_m, psi_rad, ...]; obstacles (M, 3) [cx_m, cy_m, radius_m];
    current_xy (2,) m/s.  Rows of obstacles beyond ``influence_m`` get A = 0, b = -inf (no bound).
    """
    q, G = _look_ahead(auv_state, config.lookahead_m)
    dist, n = _away(q, obstacles[:, :2])
    h = dist - obstacles[None, :, 2] - config.keep_m - config.lookahead_m
    A = np.einsum("imd,idk->imk", n, G)
    b = -config.rate_per_s * h - n @ np.asarray(current_xy, float)
    far = h > config.influence_m
    A[far], b[far] = 0.0, -np.inf
    return A, b, h


def separation_rows(auv_state: np.ndarray, auv_vel_xy: np.ndarray, current_xy, config: SafetyFilterConfig):
    """The AUV-to-AUV half-planes of each AUV: A (N, N, 2), b (N, N) with A u >= b required, and
    h (N, N) m; row (i, k) keeps AUV i's look-ahead point ``separation_m`` from AUV k's, taking k to
    go on at its over-ground velocity auv_vel_xy[k] (N, 2) m/s.  The diagonal and pairs beyond
    ``influence_m`` bind nothing (A = 0, b = -inf)."""
    q, G = _look_ahead(auv_state, config.lookahead_m)
    dist, n = _away(q, q)  # (i, k): from k's point to i's
    h = dist - config.separation_m
    A = np.einsum("ikd,idj->ikj", n, G)
    b = (-config.rate_per_s * h - n @ np.asarray(current_xy, float)
         + (n * np.asarray(auv_vel_xy, float)[None, :, :]).sum(-1))
    off = (h > config.influence_m) | np.eye(len(q), dtype=bool)
    A[off], b[off] = 0.0, -np.inf
    return A, b, h


def nearest_safe_action(u_ref, A, b, low, high) -> np.ndarray:
    """argmin ((u - u_ref) / (high - low))^2 summed, subject to A u >= b and low <= u <= high.

    u_ref (2,), A (M, 2), b (M,), low, high (2,).  Exact: a 2-D QP's optimum is u_ref clipped,
    its projection onto one constraint's line or box edge, or a vertex of two of them; every
    candidate is formed and the cheapest feasible one returned.  None feasible: the candidate
    whose worst violation (in units of |A_i|) is least.
    """
    u_ref, low, high = (np.asarray(x, float) for x in (u_ref, low, high))
    scale = high - low
    keep = np.isfinite(b)
    A, b = np.asarray(A, float)[keep], np.asarray(b, float)[keep]
    # Every line: the constraints' a.u = b and the box's four edges.
    lines = [(a, bi) for a, bi in zip(A, b) if np.hypot(*a) > 1e-12]
    lines += [(np.array([1.0, 0.0]), low[0]), (np.array([1.0, 0.0]), high[0]),
              (np.array([0.0, 1.0]), low[1]), (np.array([0.0, 1.0]), high[1])]
    candidates = [np.clip(u_ref, low, high)]
    for a, bi in lines:  # projection in the scaled metric: u = u_ref + t S^2 a
        sa = scale * scale * a
        candidates.append(u_ref + (bi - a @ u_ref) / (a @ sa) * sa)
    for (a1, b1), (a2, b2) in itertools.combinations(lines, 2):
        m = np.array([a1, a2])
        if abs(np.linalg.det(m)) > 1e-12:
            candidates.append(np.linalg.solve(m, [b1, b2]))
    cand = np.array(candidates)
    norms = np.maximum(np.hypot(A[:, 0], A[:, 1]), 1e-12) if len(A) else np.ones(0)
    in_box = np.all((cand >= low - 1e-9) & (cand <= high + 1e-9), axis=1)
    violation = np.max((b[None, :] - cand @ A.T) / norms, axis=1, initial=0.0)
    cost = (((cand - u_ref) / scale) ** 2).sum(axis=1)
    feasible = in_box & (violation <= 1e-9)
    if feasible.any():
        best = np.flatnonzero(feasible)[np.argmin(cost[feasible])]
    else:
        boxed = np.flatnonzero(in_box)
        best = boxed[np.argmin(violation[boxed] + 1e-12 * cost[boxed])]
    return np.clip(cand[best], low, high)


class SafetyFilter:
    """``policy`` whose actions pass through the CBF filter (see the module docstring): clear of the
    obstacles and of the other AUVs.

    A policy of the protocol (``name``, ``reset(env)``, ``act(obs, world)``), named
    ``POLICY+cbf``.  It reads the true world state (AUV poses, obstacles, current), as the
    APF and MPC experts do.  ``interventions`` counts the AUV-steps whose action it changed;
    ``obstacle_interventions`` and ``separation_interventions`` those where an obstacle's or another
    AUV's condition failed (one AUV-step may count in both); ``last_barriers`` (N,) int of the last
    step: 0 unchanged, 1 an obstacle's condition failed, 2 another AUV's, 3 both.
    """

    def __init__(self, policy, config: SafetyFilterConfig = SafetyFilterConfig()):
        self.policy, self.config = policy, config
        self.name = f"{getattr(policy, 'name', 'policy')}+cbf"
        self.interventions = self.obstacle_interventions = self.separation_interventions = 0
        self.last_barriers = np.zeros(0, dtype=int)

    def check_env(self, env) -> None:
        """The wrapped policy's own check that it fits ``env`` (a learned policy's N and sizes), if it has one."""
        check = getattr(self.policy, "check_env", None)
        if check is not None:
            check(env)

    def reset(self, env) -> None:
        self.policy.reset(env)
        space = env.action_space(env.possible_agents[0])
        self._low, self._high = np.asarray(space.low, float), np.asarray(space.high, float)
        self.interventions = self.obstacle_interventions = self.separation_interventions = 0
        self.last_barriers = np.zeros(0, dtype=int)

    def act(self, obs: np.ndarray, world) -> np.ndarray:
        """(N, 2) actions: the policy's, changed where a barrier condition would fail."""
        u = np.clip(np.asarray(self.policy.act(obs, world), float), self._low, self._high)
        A, b, _ = separation_rows(world.auv_state, world.auv_vel_xy, world.current_xy, self.config)
        n_sep = A.shape[1]  # the rows of the other AUVs come first, then the obstacles'
        if len(world.obstacles):
            A_o, b_o, _ = barrier_rows(world.auv_state, world.obstacles, world.current_xy, self.config)
            A, b = np.concatenate([A, A_o], axis=1), np.concatenate([b, b_o], axis=1)
        out = u.copy()
        self.last_barriers = np.zeros(len(u), dtype=int)
        for i in range(len(u)):
            fails = A[i] @ u[i] < b[i]
            if fails.any():
                out[i] = nearest_safe_action(u[i], A[i], b[i], self._low, self._high)
                self.last_barriers[i] = 1 * fails[n_sep:].any() + 2 * fails[:n_sep].any()
        self.interventions += int(np.count_nonzero(self.last_barriers))
        self.obstacle_interventions += int(np.count_nonzero(self.last_barriers & 1))
        self.separation_interventions += int(np.count_nonzero(self.last_barriers & 2))
        if self.last_barriers.any():
            observe_applied(self.policy, out)  # what the AUVs get is the filtered action
        return out

    def observe_applied(self, action) -> None:
        """Passed on to the wrapped policy (as the DAgger relabeller uses it)."""
        observe_applied(self.policy, action)

    def episode_extras(self) -> dict[str, np.ndarray]:
        """The wrapped policy's extras and, each (1,), ``cbf_interventions`` (AUV-steps changed this
        episode), ``cbf_obstacle_interventions`` and ``cbf_separation_interventions`` (by the barrier
        that failed)."""
        from fisher.protocol import episode_extras
        extras = episode_extras(self.policy)
        extras["cbf_interventions"] = np.array([self.interventions])
        extras["cbf_obstacle_interventions"] = np.array([self.obstacle_interventions])
        extras["cbf_separation_interventions"] = np.array([self.separation_interventions])
        return extras
