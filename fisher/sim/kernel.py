"""The compiled step of a batch of episodes (numba).

One loop over episodes, then over AUVs, reading top to bottom: clip the
action, move the AUVs (Fossen + low-level control + current for sim2,
particles for sim1), move the current and the target, then sense: distances,
sonar, connectivity, reward terms, observation, termination.  Every formula
comes from its own module (dynamics, sonar, connectivity, reward, noise); this
file only wires them together so that a step costs microseconds, not a
hundred numpy calls.  Arrays are batch-first: B episodes of N AUVs, M
obstacles, P path points.

Target paths: row b of ``path`` (B, P, 2) holds that episode's path, uniform
in arc length; a row with fewer than P points is padded with NaN after its
last point (layouts may differ in their number of points, see
:func:`fisher.sim.scenarios.resample_path`).  The kernel finds a padded row's
length by bisection; unpadded rows cost nothing extra.

Numerical divergence: when the Fossen step gives an AUV a non-finite state,
or a speed beyond 100 (v_max + 1) m/s or a turn rate beyond 100 (w_max + 1)
rad/s (numerically, not physically, reachable: float32 observations would
overflow long before float64 states do), that AUV keeps its last state, the
episode ends with status ``numerical_divergence`` (a terminal reason), and
its observation, computed from the kept state, stays finite.
"""
from __future__ import annotations

import math
from collections import namedtuple
from functools import lru_cache

import numba
import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.dynamics.discretize import make_step
from types import SimpleNamespace

from fisher.dynamics.fossen import MATH_OPS, make_lowlevel, make_rhs
from fisher.dynamics.params import LowLevelParams, VehicleParams
from fisher.sim import reward as _rw
from fisher.sim import sonar as _sonar
from fisher.sim.connectivity import lambda2_of_laplacian
from fisher.sim.names import STATUS_NAMES
from fisher.sim.noise import normal_pair

MODE_FOSSEN, MODE_VELOCITY, MODE_UNICYCLE = 0, 1, 2
STATUS_RUNNING, STATUS_COLLISION, STATUS_LOST, STATUS_TIME_LIMIT, STATUS_DIVERGED = (
    STATUS_NAMES.index(n) for n in ("", "collision", "target_lost", "time_limit", "numerical_divergence"))
DIVERGENCE_FACTOR = 100.0  # a speed beyond 100 (v_max + 1) m/s or a rate beyond 100 (w_max + 1) rad/s diverged

KernelConfig = namedtuple("KernelConfig", [
    "mode", "v_max", "w_max", "d_min", "d_safe", "collision_m", "lambda0", "lambda_max",
    "w1", "w2", "w3", "ra", "rb", "r_c", "lost_limit_steps", "n_obs",
    "sl", "ts", "di", "dt_db", "nl", "alpha", "sigma_range", "sigma_bearing", "sigma_vel",
    "cur_phi", "cur_sig",
])

# Scalar ops for the model closures; numba needs its own compiled clip.
NUMBA_OPS = SimpleNamespace(cos=MATH_OPS.cos, sin=MATH_OPS.sin, abs=MATH_OPS.abs, clip=numba.njit(MATH_OPS.clip))

_tl = numba.njit(_sonar.transmission_loss_db)
_active = numba.njit(_sonar.active_margin_db)
_snr = numba.njit(_sonar.snr_db)
_track = numba.njit(_rw.tracking_term)
_prox = numba.njit(_rw.proximity_term)
_cons = numba.njit(_rw.consistency_term)
_combine = numba.njit(_rw.combine)


_wrap = numba.njit(wrap_angle)


@numba.njit
def sense_episode(cfg, b, auv, vel_xy, tgt_pos, tgt_vel, obst, key, step_idx,
                  obs, rew, terms, lam, meas):
    """Sensing, reward terms and observation of episode ``b`` (in place).

    Returns (collided, min target distance in m).
    """
    n = auv.shape[1]
    m = obst.shape[1]
    tx, ty = tgt_pos[b, 0], tgt_pos[b, 1]
    noisy = cfg.sigma_range > 0.0 or cfg.sigma_bearing > 0.0 or cfg.sigma_vel > 0.0

    # Pairwise distances, SNR-weighted Laplacian and its algebraic connectivity.
    dij = np.empty((n, n))
    lap = np.zeros((n, n))
    collided = False
    for i in range(n):
        dij[i, i] = 0.0
        for j in range(i + 1, n):
            d = math.hypot(auv[b, j, 0] - auv[b, i, 0], auv[b, j, 1] - auv[b, i, 1])
            dij[i, j] = d
            dij[j, i] = d
            if d <= cfg.collision_m:
                collided = True
            a = _snr(_tl(d, cfg.alpha), cfg.sl, cfg.nl, cfg.di)
            if a >= cfg.dt_db:
                lap[i, j] = -a
                lap[j, i] = -a
                lap[i, i] += a
                lap[j, j] += a
    lam_b = lambda2_of_laplacian(lap)
    lam[b] = lam_b
    r_l = _cons(lam_b, cfg.lambda0, cfg.lambda_max)

    # Target distances; the team term is the nearest AUV's excess.
    dmin = np.inf
    r_tc = np.inf
    for i in range(n):
        d = math.hypot(tx - auv[b, i, 0], ty - auv[b, i, 1])
        dmin = min(dmin, d)
        r_tc = min(r_tc, _track(d, cfg.d_min))

    surf = np.empty(m)
    chosen = np.empty(cfg.n_obs, dtype=np.int64)
    for i in range(n):
        xi, yi, psi = auv[b, i, 0], auv[b, i, 1], auv[b, i, 2]
        c, s = math.cos(psi), math.sin(psi)
        vxi, vyi = vel_xy[b, i, 0], vel_xy[b, i, 1]

        # Reward terms.
        r_o = 0.0
        for j in range(n):
            if j != i:
                r_o += _prox(dij[i, j], cfg.d_safe)
        for k in range(m):
            surf[k] = math.hypot(obst[b, k, 0] - xi, obst[b, k, 1] - yi) - obst[b, k, 2]
            r_o += _prox(surf[k], cfg.d_safe)
            if surf[k] <= 0.0:
                collided = True
        dti = math.hypot(tx - xi, ty - yi)
        r_ti = _track(dti, cfg.d_min)
        terms[b, i, 0] = r_tc
        terms[b, i, 1] = r_ti
        terms[b, i, 2] = r_o
        terms[b, i, 3] = r_l
        rew[b, i] = _combine(r_tc, r_ti, r_o, r_l, cfg.ra, cfg.rb, cfg.w1, cfg.w2, cfg.w3)

        # Target measurement: range/bearing (+ Doppler velocity) with sonar noise.
        rng_m = dti
        brg = math.atan2(ty - yi, tx - xi)
        dvx, dvy = tgt_vel[b, 0] - vxi, tgt_vel[b, 1] - vyi
        if noisy:
            base = (step_idx[b] * (n + 1) + i) * 4
            n0, n1 = normal_pair(key[b], base)
            n2, n3 = normal_pair(key[b], base + 1)
            rng_m = max(rng_m + cfg.sigma_range * n0, 0.0)
            brg = brg + cfg.sigma_bearing * n1
            dvx += cfg.sigma_vel * n2
            dvy += cfg.sigma_vel * n3
        meas[b, i, 0] = rng_m
        meas[b, i, 1] = brg
        meas[b, i, 2] = 1.0 if dti <= cfg.r_c else 0.0
        rx, ry = rng_m * math.cos(brg), rng_m * math.sin(brg)

        # Observation in AUV i's heading frame (rotate world vectors by -psi).
        o = 0
        obs[b, i, o] = c * rx + s * ry
        obs[b, i, o + 1] = -s * rx + c * ry
        obs[b, i, o + 2] = c * dvx + s * dvy
        obs[b, i, o + 3] = -s * dvx + c * dvy
        o += 4
        for j in range(n):
            if j == i:
                continue
            px, py = auv[b, j, 0] - xi, auv[b, j, 1] - yi
            qx, qy = vel_xy[b, j, 0] - vxi, vel_xy[b, j, 1] - vyi
            obs[b, i, o] = c * px + s * py
            obs[b, i, o + 1] = -s * px + c * py
            obs[b, i, o + 2] = c * qx + s * qy
            obs[b, i, o + 3] = -s * qx + c * qy
            o += 4
        # The n_obs nearest detected obstacles as (EM cos, EM sin); EM = 0 when fewer.
        n_chosen = 0
        for slot in range(cfg.n_obs):
            best = -1
            for k in range(m):
                taken = False
                for q in range(n_chosen):
                    if chosen[q] == k:
                        taken = True
                if not taken and surf[k] < cfg.r_c and (best < 0 or surf[k] < surf[best]):
                    best = k
            if best >= 0:
                chosen[n_chosen] = best
                n_chosen += 1
                em = _active(_tl(max(surf[best], 0.0), cfg.alpha), cfg.sl, cfg.ts, cfg.nl, cfg.di, cfg.dt_db)
                em = max(em, 0.0)
                th = math.atan2(obst[b, best, 1] - yi, obst[b, best, 0] - xi) - psi
                obs[b, i, o] = em * math.cos(th)
                obs[b, i, o + 1] = em * math.sin(th)
            else:
                obs[b, i, o] = 0.0
                obs[b, i, o + 1] = 0.0
            o += 2
    return collided, dmin


@lru_cache(maxsize=None)
def build_kernels(params: VehicleParams, ll: LowLevelParams, dt_s: float, method: str, parallel: bool = False):
    """Compile (step, sense) for one vehicle, controller, period and integrator.

    ``parallel`` spreads the episodes over threads (numba prange); it pays off
    for large batches and costs thread start-up for small ones.
    """
    loop = numba.prange if parallel else range
    rhs = numba.njit(make_rhs(params, NUMBA_OPS))
    lowlevel = numba.njit(make_lowlevel(params, ll, NUMBA_OPS))
    integrate = numba.njit(make_step(rhs, dt_s, method))
    dt = float(dt_s)

    @numba.njit
    def finish_episode(cfg, b, diverged, collided, dmin, lost, step_idx, max_steps, tgt_s, path_len, status):
        if dmin > cfg.r_c:
            lost[b] += 1
        else:
            lost[b] = 0
        if diverged:
            status[b] = STATUS_DIVERGED
        elif collided:
            status[b] = STATUS_COLLISION
        elif lost[b] >= cfg.lost_limit_steps:
            status[b] = STATUS_LOST
        elif step_idx[b] >= max_steps[b] or tgt_s[b] >= path_len[b]:
            status[b] = STATUS_TIME_LIMIT
        else:
            status[b] = STATUS_RUNNING

    @numba.njit(parallel=parallel)
    def sense(cfg, active, auv, vel_xy, tgt_pos, tgt_vel, obst, key, step_idx, obs, rew, terms, lam, meas):
        """Observation of every active episode without moving anything (after reset)."""
        for b in loop(auv.shape[0]):
            if active[b]:
                sense_episode(cfg, b, auv, vel_xy, tgt_pos, tgt_vel, obst, key, step_idx, obs, rew, terms, lam, meas)

    @numba.njit(parallel=parallel)
    def step(cfg, active, act, clip_count, auv, vel_xy, cur, cur_mean, tgt_s, tgt_pos, tgt_vel, path,
             path_len, speed, obst, key, step_idx, max_steps, lost, obs, rew, terms, lam, meas, status):
        """Advance every active episode by one control period dt."""
        n = auv.shape[1]
        n_path = path.shape[1]
        lim_v = DIVERGENCE_FACTOR * (cfg.v_max + 1.0)
        lim_r = DIVERGENCE_FACTOR * (cfg.w_max + 1.0)
        for b in loop(auv.shape[0]):
            if not active[b]:
                continue
            diverged = False
            cx, cy = cur[b, 0], cur[b, 1]
            for i in range(n):
                a0, a1 = act[b, i, 0], act[b, i, 1]
                if cfg.mode == MODE_VELOCITY:
                    sp = math.hypot(a0, a1)
                    if sp > cfg.v_max:
                        a0 *= cfg.v_max / sp
                        a1 *= cfg.v_max / sp
                        clip_count[b, i] += 1
                else:
                    c0 = min(max(a0, 0.0), cfg.v_max)
                    c1 = min(max(a1, -cfg.w_max), cfg.w_max)
                    if c0 != a0 or c1 != a1:
                        clip_count[b, i] += 1
                    a0, a1 = c0, c1
                act[b, i, 0] = a0
                act[b, i, 1] = a1

                x, y, psi = auv[b, i, 0], auv[b, i, 1], auv[b, i, 2]
                if cfg.mode == MODE_FOSSEN:
                    u, v, r = auv[b, i, 3], auv[b, i, 4], auv[b, i, 5]
                    X, N = lowlevel(u, v, r, a0, a1)
                    s = integrate((x, y, psi, u, v, r), X, N, cx, cy)
                    if (math.isfinite(s[0]) and math.isfinite(s[1]) and math.isfinite(s[2])
                            and abs(s[3]) <= lim_v and abs(s[4]) <= lim_v and abs(s[5]) <= lim_r):
                        x, y, psi, u, v, r = s[0], s[1], s[2], s[3], s[4], s[5]  # (NaN fails the <=)
                        cp, sp_ = math.cos(psi), math.sin(psi)
                        vel_xy[b, i, 0] = cp * u - sp_ * v + cx
                        vel_xy[b, i, 1] = sp_ * u + cp * v + cy
                    else:  # keep the last finite state; the episode ends below
                        diverged = True
                elif cfg.mode == MODE_VELOCITY:
                    x += dt * a0
                    y += dt * a1
                    u, v = math.hypot(a0, a1), 0.0
                    new_psi = math.atan2(a1, a0) if u > 1e-9 else psi
                    r = _wrap(new_psi - psi) / dt
                    psi = new_psi
                    vel_xy[b, i, 0] = a0
                    vel_xy[b, i, 1] = a1
                else:
                    x += dt * a0 * math.cos(psi)
                    y += dt * a0 * math.sin(psi)
                    psi += dt * a1
                    u, v, r = a0, 0.0, a1
                    vel_xy[b, i, 0] = u * math.cos(psi)
                    vel_xy[b, i, 1] = u * math.sin(psi)
                auv[b, i, 0], auv[b, i, 1], auv[b, i, 2] = x, y, _wrap(psi)
                auv[b, i, 3], auv[b, i, 4], auv[b, i, 5] = u, v, r

            # Current: slow first-order Gauss-Markov variation about its mean.
            if cfg.cur_sig > 0.0:
                g0, g1 = normal_pair(key[b], (step_idx[b] * (n + 1) + n) * 4)
                cur[b, 0] = cur_mean[b, 0] + cfg.cur_phi * (cur[b, 0] - cur_mean[b, 0]) + cfg.cur_sig * g0
                cur[b, 1] = cur_mean[b, 1] + cfg.cur_phi * (cur[b, 1] - cur_mean[b, 1]) + cfg.cur_sig * g1

            # Target: constant speed along its path (resampled uniformly in arc length).
            s_new = min(tgt_s[b] + speed[b] * dt, path_len[b])
            tgt_s[b] = s_new
            n_row = n_path
            if math.isnan(path[b, n_path - 1, 0]):  # padded: the first NaN row ends the path
                lo, hi = 1, n_path - 1  # path[b, lo] is a point, path[b, hi] padding
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    if math.isnan(path[b, mid, 0]):
                        hi = mid
                    else:
                        lo = mid
                n_row = hi
            seg = path_len[b] / (n_row - 1)
            f = s_new / seg
            k = min(int(f), n_row - 2)
            f -= k
            ex, ey = path[b, k + 1, 0] - path[b, k, 0], path[b, k + 1, 1] - path[b, k, 1]
            tgt_pos[b, 0] = path[b, k, 0] + f * ex
            tgt_pos[b, 1] = path[b, k, 1] + f * ey
            el = math.hypot(ex, ey)
            if el > 0.0 and s_new < path_len[b]:
                tgt_vel[b, 0] = speed[b] * ex / el
                tgt_vel[b, 1] = speed[b] * ey / el
            else:
                tgt_vel[b, 0] = 0.0
                tgt_vel[b, 1] = 0.0

            step_idx[b] += 1
            collided, dmin = sense_episode(cfg, b, auv, vel_xy, tgt_pos, tgt_vel, obst, key, step_idx,
                                           obs, rew, terms, lam, meas)
            finish_episode(cfg, b, diverged, collided, dmin, lost, step_idx, max_steps, tgt_s, path_len, status)

    return step, sense
