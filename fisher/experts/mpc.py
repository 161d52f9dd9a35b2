"""Model-predictive formation-tracking expert for sim2 (CasADi, multiple shooting).

Prediction model
----------------
The sim2 vehicle itself, not a reduced model: the 3-DOF Fossen REMUS 100
right-hand side of :mod:`fisher.dynamics` (``make_rhs``) closed by its
low-level surge-speed / yaw-rate controller (``make_lowlevel``), state
[x_m, y_m, psi_rad, u_mps, v_mps, r_radps] and input a = [v_des_mps,
w_des_radps] per AUV, the world-state ocean current held constant over the
horizon.  Why the full model: it costs little (6 states per AUV; the QP, not
the model, dominates the solve time), and a turning REMUS side-slips by
~0.1 m/s, which matters next to obstacles.  One change from
``closed_loop_model``: the thrust and moment clip is removed.  Inside the
limits the two are the same model (the controller makes surge and yaw rate
exact first-order lags, tau_u = 1 s, tau_r = 0.3 s); the clipped one is
nonsmooth, which stalls a Newton-type solver.  The limits only bite on speed
steps above ~1.2 m/s (braking from full speed is then ~20 % slower than
planned), which the 12.5 Hz re-planning absorbs; ``thrust_limits=True`` adds
them as path constraints X(x, a) in [x_min, x_max], |N(x, a)| <= n_max
(works with ipopt; sqpmethod/qrqp then meets degenerate active sets).

Horizon and discretisation
--------------------------
H = 20 shooting intervals of 0.4 s (8 s, ~10 m of target motion), one RK4
step of the continuous closed loop per interval.  The plan is re-solved at
every env step (12.5 Hz) from the previous plan shifted by 0.08 s; its first
input is applied.

Optimal control problem (one NLP, built once; per step only parameters change)
-----------------------------------------------------------------------------
Decision variables, stage by stage (the order fatrop's structure detection
needs): X_k (6 N) for k = 0..H, inputs U_k (2 N) for k < H, slacks S_k for
k >= 1 (one obstacle slack per AUV, one separation slack per AUV pair).

    min  sum_k sum_i  w_pos_k |p_ik - r_ik|^2                       to the formation slot r_ik
                    + w_vel   |v_ik - r'_ik|^2                      moving as the slot moves
       + sum_k sum_i  w_dv dv_ik^2 + w_dw dw_ik^2                   input rate (da_0 vs. last action)
       + sum_k rho_2 |S_k|^2                                        soft constraints
    s.t. X_0 = x_0,  X_{k+1} = RK4(X_k, U_k, current)               multiple shooting
         0 <= v_des <= v_max,  |w_des| <= w_max                     input bounds (exact)
         |p_ik - c_j| - r_j >= d_safe + margin - S_ik               obstacle SURFACE clearance
         |p_ik - p_lk|     >= d_sep + margin - S_ilk                inter-AUV separation

p_ik position, v_ik over-ground velocity (through the water + current) of
AUV i at stage k, w_pos_H = 5 w_pos (terminal), c_j, r_j each AUV's 2 nearest
obstacles (unused ones padded far away).  d_safe = 8 m with a 1 m margin,
d_sep = 8 m with 0.5 m.  The slacks keep the NLP feasible from any state.
They are free with a quadratic penalty (rho_2 = 1e4): an active constraint
gives way by lambda / (2 rho_2), millimetres, well inside the margins.  The
exact-penalty alternative (``rho_l1 > 0``: slacks >= 0 plus an L1 term) is
there, but made qrqp cycle on the degenerate vertex "constraint active and
slack at zero" for seconds per QP in the N = 4 gap passage (measured).

Formation slots (world frame, around the target)
------------------------------------------------
The formation is :mod:`fisher.experts.formation`'s, shared with the APF
expert: the nominal shape of :func:`~fisher.experts.formation.formation_slots`
(the nearest AUVs d_min = 12 m behind the target; N = 2 side by side
14.02 m apart, N = 3 a triangle, N = 4 a square of side 11.8 m, each with
the paper's expert consistency 100.1 / 150.2 / 200.2), carried along the
constant-velocity target prediction from the world state.  The geometry
adapts to obstacles (:class:`~fisher.experts.formation.RotateSqueezePlanner`):
each step it rotates the formation about the target by beta (to circle an
obstacle on its outside) or blends it by s into a single-file column on the
target's own trail (to squeeze through the 20 m gap of scenarios 3/4, whose
safe corridor is 4 m wide; column spacing at least d_sep + margin + 0.5 m),
picking the cheapest candidate whose slots stay clear, and moving (s, beta)
towards it at a bounded rate.  The constraints, not the slots, keep the AUVs
safe: slots are only where the AUVs want to be.  Slots go to AUVs once per
episode, by least total squared distance at the start.

Solvers and modes
-----------------
The NLP and its solvers are :mod:`fisher.experts.mpc_nlp`.  ``solver="ipopt"``
(the default: interior point, exact Hessian, warm-started primal and dual,
stopping at the first "acceptable" iterate), ``"sqpmethod"`` (CasADi SQP, Gauss-Newton Hessian, QP by
``qpsol="qrqp"``), or ``"fatrop"`` (structure detection "auto").
``mode="centralized"``: one NLP for all N AUVs; ``"distributed"``: one NLP
per AUV (one solver, built once, called N times per step, in Jacobi
fashion), the others' predicted paths from their last plans as parameters.

Real time
---------
Every control step's solves share a budget of ``solve_time_fraction`` of the
env's control period (0.6 x 80 ms = 48 ms), enforced by the solver's
iteration callback (it does not start an iteration that would end past the
deadline) on top of the iteration limit ``max_iter``; in distributed mode the
AUVs' solves split what is left of it.  An iterate stopped there is treated
like one at the iteration limit (below).  So where the deadline bites (a hard
step, or a machine busy with other jobs) the plan flown depends on the
machine's speed and load; ``solve_time_fraction=None`` drops the deadline
(iteration limits only) for reproducible runs, e.g. demonstrations to learn
from.  The first plan, from a cold start,
is solved in ``reset`` (before the first control step, without the budget),
so no control step has to chain cold-start solves.  ipopt is the default
because it was measured faster than sqpmethod at N = 4 (scenario 4, seed 0,
whole episode, one core of a shared, loaded 2-core machine; per-step planning
time mean / p95 / worst): with this bound ipopt 13.0 / 22.5 / 46.9 ms,
sqpmethod 18.6 / 42.5 / 80.8 ms (its QPs cannot be interrupted); before it
ipopt 18.2 / 32.9 / 586 ms and sqpmethod 19.5 / 48.7 / 1252 ms, the worst
steps the first one, which chained cold-start solves.  At N = 2 sqpmethod is
the faster (3.7 vs 5.2 ms mean), but both are far inside the budget there.
``benchmarks/test_bench_mpc.py`` measures these figures.

Failures never stop a rollout.  A step is "converged", "feasible" (the
iteration limit or the deadline was hit, but no constraint is violated by
more than ``accept_violation``: the iterate is flown, as in real-time-iteration
MPC) or "failed" (anything else, or an exception): then the policy flies the
previous plan shifted by one env step, or, with no plan yet, a safe default
(the target's speed, turning to its heading).  If the deadline cut the solve
short, the next step goes on from the unfinished iterate and its duals;
otherwise it starts from the plan flown, without duals.
``episode_extras()`` reports per-step ``solver_failures``, ``solver_stopped``
(the deadline cut a solve short), ``solve_time_s`` and ``solve_cpu_s``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.experts.formation import EXPERT_PAIR_SPACING_M, RotateSqueezePlanner
from fisher.experts.mpc_nlp import NA, NX, SOLVERS, ShootingNLP
from fisher.sim.batch import WorldState
from fisher.table1 import D_MIN_M, D_SAFE_M

MODES = ("centralized", "distributed")
_FAR_M = 1e4  # padding obstacles sit here with zero radius


# ====================================================================== config
@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`MPCPolicy` (SI units).  Defaults are the tuned expert.

    The action box (v_max, w_max) and the control period are the env's
    (``env.config.limits``), not settings.  Problem: ``horizon`` intervals of
    ``dt_s`` (8 s), ``n_substeps`` RK4 steps per interval.  Formation
    (:class:`~fisher.experts.formation.RotateSqueezePlanner`): the nearest AUVs
    ``d_min_m`` from the target, the shape's consistency that of AUVs
    ``pair_spacing_m`` apart; ``adapt_slots=False`` keeps the nominal shape
    everywhere.  Constraints: obstacle surface clearance ``d_safe_m +
    obstacle_margin_m`` against each AUV's ``max_obstacles`` nearest
    obstacles, separation ``d_sep_m + sep_margin_m``.  Weights as in the module
    docstring.  Solver: ``solver`` in SOLVERS, ``qpsol`` for sqpmethod,
    ``max_iter`` NLP iterations per solve, tolerances ``tol_pr``/``tol_du``
    (ipopt: stop early at ``acceptable_tol_du``/``acceptable_tol_pr``; None:
    off), ``accept_violation`` (module docstring), ``solve_time_fraction`` of
    the control period for all of a step's solves, ``cold_start_solves`` chained
    solves for the first plan (in ``reset``).
    """

    mode: str = "centralized"
    solver: str = "ipopt"
    qpsol: str = "qrqp"
    hessian: str = "exact"  # ipopt: "exact" or "gauss-newton" (sqpmethod: always Gauss-Newton)
    horizon: int = 20
    dt_s: float = 0.4
    n_substeps: int = 1
    # formation
    d_min_m: float = D_MIN_M
    pair_spacing_m: float = EXPERT_PAIR_SPACING_M
    adapt_slots: bool = True
    slot_margin_m: float = 0.5  # slots are kept this far outside the constraint boundary
    # constraints
    d_safe_m: float = D_SAFE_M
    obstacle_margin_m: float = 1.0
    d_sep_m: float = D_SAFE_M  # Table I's danger distance applies to other AUVs too
    sep_margin_m: float = 0.5
    max_obstacles: int = 2  # per AUV: its nearest ones
    thrust_limits: bool = False
    # cost weights
    w_pos: float = 1.0
    w_terminal: float = 5.0
    w_vel: float = 1.0
    w_dv: float = 4.0
    w_dw: float = 10.0
    rho_l1: float = 0.0  # > 0: exact L1 penalty with slacks >= 0 (qrqp then cycles on degenerate vertices)
    rho_l2: float = 1e4  # quadratic penalty on free slacks: an active constraint gives way by lambda / (2 rho_l2)
    # solver
    max_iter: int | None = None  # None: 10 for sqpmethod (warm-started SQP), 50 for the interior-point ones
    tol_pr: float = 1e-4  # constraint violation (m, m/s, rad/s) for convergence
    tol_du: float = 1e-2  # stationarity (cost units; the cost is O(100))
    acceptable_tol_du: float | None = 0.05
    acceptable_tol_pr: float = 1e-3
    accept_violation: float = 0.02  # an unconverged iterate this feasible (m, m/s, rad) is still flown
    solve_time_fraction: float | None = 0.6  # of the control period (the rest: env step, planner); None: no deadline
    cold_start_solves: int = 5  # the first plan re-solves from its own iterate up to this often

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"MPCConfig.mode must be one of {MODES}, got {self.mode!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"MPCConfig.solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.solver == "fatrop" and not ca.has_nlpsol("fatrop"):
            raise ValueError("MPCConfig.solver='fatrop' is not available in this CasADi build "
                             f"(casadi {ca.__version__}); choose solver= one of "
                             f"{tuple(s for s in SOLVERS if ca.has_nlpsol(s))}")
        if self.solver == "sqpmethod" and not ca.has_conic(self.qpsol):
            raise ValueError(f"MPCConfig.qpsol={self.qpsol!r} is not available; try 'qrqp' or 'osqp'")
        if self.max_iter is None:
            object.__setattr__(self, "max_iter", 10 if self.solver == "sqpmethod" else 50)
        checks = [("horizon", self.horizon >= 2, ">= 2"), ("dt_s", self.dt_s > 0, "> 0"),
                  ("n_substeps", self.n_substeps >= 1, ">= 1"), ("max_obstacles", self.max_obstacles >= 1, ">= 1"),
                  ("max_iter", self.max_iter >= 0, ">= 0"), ("d_min_m", self.d_min_m > 0, "> 0"),
                  ("pair_spacing_m", self.pair_spacing_m > 0, "> 0"),
                  ("solve_time_fraction", self.solve_time_fraction is None or 0 < self.solve_time_fraction <= 1,
                   "in (0, 1] or None"),
                  ("cold_start_solves", self.cold_start_solves >= 1, ">= 1"),
                  ("hessian", self.hessian in ("exact", "gauss-newton"), "'exact' or 'gauss-newton'"),
                  ("acceptable_tol_du", self.acceptable_tol_du is None or self.acceptable_tol_du >= self.tol_du,
                   f">= tol_du ({self.tol_du}) or None")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"MPCConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


# ================================================================== policy
@dataclass
class _Plan:
    """A solution, in the per-AUV layout: X (n, H+1, 6), U (n, H, 2), S (H, ns); duals."""

    X: np.ndarray
    U: np.ndarray
    S: np.ndarray
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


def _shift(arr: np.ndarray, frac: float, axis: int = 1) -> np.ndarray:
    """Resample ``arr`` along ``axis`` at k + frac (k = 0..K-1), holding the last value."""
    K = arr.shape[axis]
    t = np.minimum(np.arange(K) + frac, K - 1)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, K - 1)
    a = (t - lo).reshape([-1 if d == axis else 1 for d in range(arr.ndim)])
    return np.take(arr, lo, axis) * (1 - a) + np.take(arr, hi, axis) * a


class MPCPolicy:
    """The MPC expert (module docstring).  ``act(obs, world) -> (N, 2)`` [v_des, w_des].

    After each ``act``: ``plan_X`` (N, H+1, 6) and ``plan_U`` (N, H, 2) the
    plan flown (solved, or the shifted fallback), ``plan_S`` its slacks
    (H, n_slack), per AUV NLP side by side in distributed mode, and ``last_ok``
    whether this step's solve succeeded.  Per step since ``reset``:
    ``statuses`` ("converged", "feasible", "failed" per NLP), ``iterations``,
    ``solve_times`` (s: the formation update and all of the step's solves; ``solve_cpu_times`` the
    thread's CPU time in them), ``failures`` (0/1),
    ``stopped`` (0/1: the deadline cut a solve short).  ``budget_s``: the
    step's solve budget (None: none); ``reset_status``: how the first plan (solved in
    ``reset``) ended, per NLP.
    """

    name = "mpc"

    def __init__(self, config: MPCConfig = MPCConfig()):
        self.config = config
        self._key = None
        self._nlp: ShootingNLP | None = None

    # ------------------------------------------------------------ reset
    def reset(self, env) -> None:
        cfg, ec = self.config, env.config
        if ec.sim != "sim2" and not (ec.sim == "sim1" and ec.action_mode == "unicycle"):
            raise ValueError("MPCPolicy needs the (v_des, w_des) action: sim2, or sim1 with action_mode='unicycle'")
        lim = ec.limits  # the env's action box and control period: the one place they are read
        n = env.n_agents
        self.n, self.dt_env = n, float(lim.dt_s)
        self.a_lo, self.a_hi = lim.box()
        self.budget_s = None if cfg.solve_time_fraction is None else cfg.solve_time_fraction * self.dt_env
        key = (n, ec.vehicle, ec.lowlevel, lim.v_max_mps, lim.w_max_radps)
        if key != self._key:  # the NLP is built once per team size, vehicle and action box
            n_veh, n_oth = (n, 0) if cfg.mode == "centralized" else (1, n - 1)
            self._nlp = ShootingNLP(cfg, n_veh, n_oth, ec.vehicle, ec.lowlevel, lim.v_max_mps, lim.w_max_radps)
            self._key = key
        world = env.world()
        self._heading = self._target_heading(world, float(np.mean(world.auv_state[:, 2])))
        self.formation = RotateSqueezePlanner(
            n, self.dt_env, d_min_m=cfg.d_min_m, clearance_m=cfg.d_safe_m + cfg.obstacle_margin_m,
            slot_margin_m=cfg.slot_margin_m, column_min_gap_m=cfg.d_sep_m + cfg.sep_margin_m + 0.5,
            pair_spacing_m=cfg.pair_spacing_m, sonar=ec.sonar, adapt=cfg.adapt_slots)
        self.perm = self.formation.reset(world, self._heading)
        self._plans: list[_Plan | None] = [None] * (1 if cfg.mode == "centralized" else n)
        self._warm: list[_Plan | None] = [None] * len(self._plans)  # an unfinished iterate to go on from
        self._a_prev = np.zeros((n, NA))
        self._t = 0
        self.failures: list[int] = []
        self.stopped: list[int] = []
        self.solve_times: list[float] = []
        self.solve_cpu_times: list[float] = []
        self.iterations: list[int] = []
        self.statuses: list[str] = []
        self.plan_X = self.plan_U = self.plan_S = None
        self.last_ok = False
        # The first plan, from a cold start, before the first control step: it may take
        # several solves, which no control period could hold.  (The formation stays as
        # reset: step 0 updates it for this same world state.)
        self._plan_time = world.time_s
        self._plan(world, deadline=None, chain=cfg.cold_start_solves, update_formation=False)
        self.reset_status = self.statuses
        self.statuses, self.iterations = [], []

    @staticmethod
    def _target_heading(world: WorldState, fallback: float) -> float:
        v = world.target_vel
        return math.atan2(v[1], v[0]) if np.hypot(*v) > 1e-3 else fallback

    def _obstacles(self, world: WorldState) -> np.ndarray:
        """(N, M, 3): each AUV's max_obstacles nearest obstacles (by surface distance), padded
        far away with radius 0.  Per AUV, so that M = 2 covers an AUV squeezed between two."""
        M, n = self.config.max_obstacles, self.n
        out = np.zeros((n, M, 3))
        out[:, :, :2] = _FAR_M
        ob = np.asarray(world.obstacles, float).reshape(-1, 3)
        if len(ob):
            d = np.linalg.norm(world.auv_state[:, None, :2] - ob[None, :, :2], axis=-1) - ob[:, 2]  # (N, M_all)
            near = np.argsort(d, axis=1)[:, :M]
            m = near.shape[1]
            out[:, :m] = ob[near]
        return out

    # -------------------------------------------------------------- act
    def act(self, obs, world: WorldState) -> np.ndarray:
        """Actions (N, 2) [v_des_mps, w_des_radps] from the true world state (obs unused)."""
        t0, c0 = time.perf_counter(), time.thread_time()
        ok, stopped = self._plan(world, deadline=None if self.budget_s is None else t0 + self.budget_s, chain=1)
        self.solve_times.append(time.perf_counter() - t0)
        self.solve_cpu_times.append(time.thread_time() - c0)
        self.failures.append(0 if ok else 1)
        self.stopped.append(1 if stopped else 0)
        self.last_ok = ok
        self._plan_time = world.time_s
        plans = self._plans
        self.plan_X = np.concatenate([p.X for p in plans])
        self.plan_U = np.concatenate([p.U for p in plans])
        self.plan_S = np.concatenate([p.S for p in plans], axis=1)
        act = np.clip(self.plan_U[:, 0], self.a_lo, self.a_hi)
        self._a_prev = act
        self._t += 1
        return act

    def observe_applied(self, action) -> None:
        """The actions (N, 2) the AUVs got this step instead of this policy's (a safety filter's, or
        a DAgger driver's while MPC labels): the next step's input-rate term is measured from them."""
        action = np.asarray(action, float)
        if action.shape != self._a_prev.shape:
            raise ValueError(f"action must have shape {self._a_prev.shape}, got {action.shape}")
        self._a_prev = np.clip(action, self.a_lo, self.a_hi)

    def _plan(self, world: WorldState, deadline: float | None, chain: int,
              update_formation: bool = True) -> tuple[bool, bool]:
        """Update the formation and re-plan from ``world``; (solved, stopped by the deadline)."""
        cfg = self.config
        self._heading = self._target_heading(world, self._heading)
        obstacles = self._obstacles(world)
        if update_formation:
            self.formation.observe(world)
            by_slot = np.empty((self.n, 2))
            by_slot[self.perm] = world.auv_state[:, :2]
            self.formation.update(world, self._heading, np.asarray(world.obstacles, float).reshape(-1, 3), by_slot)
        # slot positions at stages 0..H+1 (rows: AUVs), velocities by central differences
        H, dt = cfg.horizon, cfg.dt_s
        P = self.formation.references(world, self._heading, dt * np.arange(H + 2))[0][self.perm]
        refs = (P[:, 1:H + 1], (P[:, 2:] - P[:, :H]) / (2 * dt))
        x0 = np.array(world.auv_state, float)
        # the plans were made at _plan_time: shift them to now (0 right after reset)
        frac = (world.time_s - self._plan_time) / cfg.dt_s
        if cfg.mode == "centralized":
            return self._solve(0, range(self.n), x0, world, refs, obstacles, None, frac, deadline, chain)
        # Jacobi iteration: every AUV sees the others' previous plans, shifted to now.
        others_all = self._predicted_positions(world, frac)
        ok, stopped = True, False
        for i in range(self.n):
            rest = [j for j in range(self.n) if j != i]
            # each AUV gets an equal share of what is left of the step's budget
            share = None if deadline is None else time.perf_counter() + (deadline - time.perf_counter()) / (self.n - i)
            ok_i, stopped_i = self._solve(i, [i], x0, world, refs, obstacles, others_all[rest], frac, share, chain)
            ok, stopped = ok and ok_i, stopped or stopped_i
        return ok, stopped

    def _predicted_positions(self, world: WorldState, frac: float) -> np.ndarray:
        """(N, H+1, 2) each AUV's positions over the horizon: its last plan, shifted to now,
        or constant over-ground velocity when it has none."""
        H, dt = self.config.horizon, self.config.dt_s
        out = world.auv_state[:, None, :2] + np.arange(H + 1)[None, :, None] * dt * world.auv_vel_xy[:, None, :]
        for i, p in enumerate(self._plans):
            if p is not None:
                out[i] = _shift(p.X[0], frac, axis=0)[:, :2]
        return out

    def _solve(self, slot_idx: int, auvs, x0, world, refs, obstacles, others, frac, deadline,
               chain: int) -> tuple[bool, bool]:
        """Solve the NLP of the AUVs ``auvs`` (slot references ``refs`` = (pos, vel), each (N, H, 2))
        and store the plan in self._plans[slot_idx]; (solved or left a feasible iterate, the
        deadline cut it short).  ``chain``: re-solve an unconverged cold start from its iterate
        up to this often."""
        nlp = self._nlp
        auvs = list(auvs)
        prev = self._plans[slot_idx]  # the plan flown last step
        start = self._warm[slot_idx] or prev  # where the solver goes on from
        guess = self._warm_start(start, x0[auvs], frac) if start is not None else self._cold_start(x0[auvs], world)
        p = nlp.pack_params(x0[auvs], self._a_prev[auvs], world.current_xy, refs[0][auvs], refs[1][auvs],
                            obstacles[auvs], others)
        status, iters, stopped, r = "failed", 0, False, None
        w0, lam = nlp.pack(*guess), ((start.lam_x, start.lam_g) if start is not None else ())
        try:
            for _ in range(1 if start is not None else chain):
                r = nlp.solve(w0, p, *lam, deadline=deadline)
                status, iters, stopped = r.status, iters + max(r.iterations, 0), stopped or r.stopped
                if status == "converged" or stopped or not np.all(np.isfinite(r.w)):
                    break
                w0, lam = r.w, (r.lam_x, r.lam_g)
        except Exception:  # noqa: BLE001 - a solver error must never stop a rollout
            status = "failed"
        ok = status != "failed"
        self.statuses.append(status)
        self.iterations.append(iters)
        self._warm[slot_idx] = None  # by default the next solve starts from the plan flown
        if ok:
            X, U, S = nlp.unpack(r.w)
            self._plans[slot_idx] = _Plan(X, np.clip(U, self.a_lo, self.a_hi), S, r.lam_x, r.lam_g)
            return ok, stopped
        if prev is not None:
            # Fly the previous plan, shifted by one env step (it already starts from the true state).
            self._plans[slot_idx] = _Plan(*self._warm_start(prev, x0[auvs], frac), None, None)
        else:
            self._plans[slot_idx] = _Plan(*self._cold_start(x0[auvs], world), None, None)
        if stopped and r is not None and np.all(np.isfinite(r.w)):
            # The deadline cut it short of feasibility: the next step goes on from this iterate and
            # its duals (as real-time iteration does), instead of starting over from the old plan,
            # which under a tight budget fails again and again.
            self._warm[slot_idx] = _Plan(*nlp.unpack(r.w), r.lam_x, r.lam_g)
        return ok, stopped

    def _warm_start(self, prev: _Plan, x0, frac):
        """The previous plan shifted by frac of an interval, starting at the true state x0 (n, 6)."""
        X = _shift(prev.X, frac, axis=1)
        U = _shift(prev.U, frac, axis=1)
        S = _shift(prev.S, frac, axis=0)
        # keep psi continuous with the measured heading (the sim may wrap it)
        X[:, :, 2] += 2 * np.pi * np.round((x0[:, 2] - X[:, 0, 2]) / (2 * np.pi))[:, None]
        X[:, 0] = x0
        return X, U, S

    def _cold_start(self, x0, world):
        """A safe default plan: hold the target's speed and turn towards its heading."""
        cfg, nlp = self.config, self._nlp
        n, H = len(x0), cfg.horizon
        X = np.zeros((n, H + 1, NX))
        U = np.zeros((n, H, NA))
        X[:, 0] = x0
        v_t = float(np.hypot(*world.target_vel))
        for k in range(H):
            for i in range(n):
                err = float(wrap_angle(self._heading - X[i, k, 2]))
                U[i, k] = [min(v_t, self.a_hi[0]), np.clip(1.5 * err, self.a_lo[1], self.a_hi[1])]
                X[i, k + 1] = np.asarray(nlp.F(X[i, k], U[i, k], world.current_xy)).ravel()
        return X, U, np.zeros((H, nlp.n_slack))

    # ---------------------------------------------------------- extras
    def episode_extras(self) -> dict[str, np.ndarray]:
        """Per env step: ``solver_failures`` (T,) 0/1, ``solver_stopped`` (T,) 0/1 (the deadline cut a
        solve short), ``solve_time_s`` (T,) the wall-clock time of the formation update and all of the
        step's solves (N in distributed mode) and ``solve_cpu_s`` (T,) this thread's CPU time in them
        (on a shared machine the difference is time the OS gave to others)."""
        return {"solver_failures": np.asarray(self.failures, dtype=np.int64),
                "solver_stopped": np.asarray(self.stopped, dtype=np.int64),
                "solve_time_s": np.asarray(self.solve_times, dtype=float),
                "solve_cpu_s": np.asarray(self.solve_cpu_times, dtype=float)}
