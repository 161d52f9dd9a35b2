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
Nominal slots sit behind the target, the nearest AUVs d_min = 12 m from it:
N = 2 side by side 14 m apart, N = 3 an equilateral triangle of side 14 m,
N = 4 a square of side 11.8 m (lambda_2 = 200.2, the paper's expert value),
carried along the constant-velocity target prediction from the world state.
The geometry adapts to obstacles (:class:`FormationPlanner`): each step it
rotates the formation about the target by beta (to circle an obstacle on
its outside) or blends it by s into a single-file column on the target's own
recorded track (to squeeze through the 20 m gap of scenarios 3/4, whose safe
corridor is 4 m wide), picking the cheapest candidate whose slots stay clear,
and moving (s, beta) towards it at a bounded rate.  The constraints, not the
slots, keep the AUVs safe: slots are only where the AUVs want to be.  Slots
go to AUVs once per episode, by least total squared distance at the start.

Solvers and modes
-----------------
``solver="sqpmethod"`` (the default: CasADi SQP, Gauss-Newton Hessian, QP by
``qpsol="qrqp"``), ``"ipopt"``, or ``"fatrop"`` (structure detection
"auto").  ``mode="centralized"``: one NLP for all N AUVs; ``"distributed"``:
one NLP per AUV (one solver, built once, called N times per step, in Jacobi
fashion), the others' predicted paths from their last plans as parameters.

Per-step solve time (one core of a shared 2-core machine, scenario 4, full
episode, sqpmethod/qrqp): N = 2 mean 3 ms (p95 7 ms), N = 4 mean 18 ms
(p95 45 ms); a full N = 2 episode runs in ~10 s.

Failures never stop a rollout.  A step is "converged", "feasible" (the
iteration limit was hit, but no constraint is violated by more than
``accept_violation``: the iterate is flown, as in real-time-iteration MPC) or
"failed" (anything else, or an exception): then the policy flies the previous
plan shifted by one env step (without its duals next time), or, with no plan
yet, a safe default (the target's speed, turning to its heading).
``episode_extras()`` reports per-step ``solver_failures`` and
``solve_time_s``.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca
import numpy as np

from fisher.dynamics.angles import wrap_angle
from fisher.dynamics.fossen import CASADI_OPS, make_lowlevel, make_rhs
from fisher.dynamics.params import LowLevelParams, VehicleParams
from fisher.sim.batch import WorldState

SOLVERS = ("sqpmethod", "ipopt", "fatrop")
MODES = ("centralized", "distributed")
NX = 6  # per-AUV state [x, y, psi, u, v, r]
NA = 2  # per-AUV input [v_des, w_des]
_FAR_M = 1e4  # padding obstacles sit here with zero radius




# ====================================================================== config
@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`MPCPolicy` (SI units).  Defaults are the tuned expert.

    Problem: ``horizon`` intervals of ``dt_s`` (8 s), ``n_substeps`` RK4 steps
    per interval.  Formation: the nearest AUVs ``d_min_m`` from the target,
    pairwise ``spacing_m`` (N = 2, 3), square side ``square_side_m`` (N = 4);
    the column gap is chosen by :func:`column_lags`; ``adapt_slots=False``
    keeps the nominal shape everywhere.  Constraints: obstacle surface
    clearance ``d_safe_m + obstacle_margin_m`` against each AUV's
    ``max_obstacles`` nearest obstacles, separation ``d_sep_m + sep_margin_m``.
    Weights as in the module docstring.  Solver: ``solver`` in SOLVERS,
    ``qpsol`` for sqpmethod, ``max_iter`` NLP iterations per step, tolerances
    ``tol_pr``/``tol_du``, ``accept_violation`` (module docstring).
    ``fail_on_steps`` (tests only): env steps at which the solver is fed a NaN
    initial state, so that it fails for real.
    """

    mode: str = "centralized"
    solver: str = "sqpmethod"
    qpsol: str = "qrqp"
    horizon: int = 20
    dt_s: float = 0.4
    n_substeps: int = 1
    # formation
    d_min_m: float = 12.0
    spacing_m: float = 14.0
    square_side_m: float = 11.8
    adapt_slots: bool = True
    slot_margin_m: float = 0.5  # slots are kept this far outside the constraint boundary
    # constraints
    d_safe_m: float = 8.0
    obstacle_margin_m: float = 1.0
    d_sep_m: float = 8.0
    sep_margin_m: float = 0.5
    max_obstacles: int = 2  # per AUV: its nearest ones
    thrust_limits: bool = False
    v_max_mps: float = 2.4
    w_max_radps: float = 1.0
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
    accept_violation: float = 0.02  # an unconverged iterate this feasible (m, m/s, rad) is still flown
    cold_start_solves: int = 5  # the first step re-solves from its own iterate up to this often
    fail_on_steps: frozenset = field(default_factory=frozenset)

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
                  ("max_iter", self.max_iter >= 0, ">= 0"), ("d_min_m", self.d_min_m > 0, "> 0")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"MPCConfig.{name} must be {allowed}, got {getattr(self, name)!r}")
        object.__setattr__(self, "fail_on_steps", frozenset(int(k) for k in self.fail_on_steps))


# ================================================================ formation
def nominal_slots(n: int, cfg: MPCConfig) -> np.ndarray:
    """Nominal slot offsets (n, 2) in the target frame (x forward, y to port), m.

    The front row is d_min from the target; N = 2: +-spacing/2 abreast;
    N = 3: equilateral triangle pointing back; N = 4: square; N >= 5: more rows.
    """
    d = cfg.d_min_m
    if n == 3:
        h = cfg.spacing_m / 2
        front = -math.sqrt(d * d - h * h)
        return np.array([[front, h], [front, -h], [front - cfg.spacing_m * math.sqrt(3) / 2, 0.0]])
    half = (cfg.spacing_m if n == 2 else cfg.square_side_m) / 2
    front = -math.sqrt(d * d - half * half)
    rows = []
    for k in range(n):  # pairs abreast, row after row (N = 2: one row; N = 4: a square)
        row, side = divmod(k, 2)
        lateral = 0.0 if (n % 2 == 1 and k == n - 1) else (half if side == 0 else -half)
        rows.append([front - row * 2 * half, lateral])
    return np.array(rows)


def column_lags(nominal: np.ndarray, cfg: MPCConfig) -> np.ndarray:
    """(n,) distance (m, along the target's own track) of each slot of the single-file column.

    The order is that of the nominal slots from front to back (ties: port
    first), so blending never swaps AUVs; the leader is d_min behind.  The gap
    (at least d_sep + margin + 0.5 m) is the one whose lambda_2 comes closest
    to the nominal formation's, so squeezing costs as little consistency as it can.
    """
    from fisher.sim.connectivity import algebraic_connectivity
    n = len(nominal)
    rank = np.empty(n)
    rank[np.lexsort((-nominal[:, 1], -nominal[:, 0]))] = np.arange(n)
    lam_nominal = float(algebraic_connectivity(nominal))
    gaps = np.arange(cfg.d_sep_m + cfg.sep_margin_m + 0.5, 20.0, 0.25)
    lam = [float(algebraic_connectivity(np.stack([-g * rank, 0 * rank], 1))) for g in gaps]
    gap = gaps[int(np.argmin(np.abs(np.array(lam) - lam_nominal)))]
    return cfg.d_min_m + gap * rank


class FormationPlanner:
    """The formation slots around the target and how they adapt to obstacles.

    Two shapes: the nominal one (:func:`nominal_slots`) carried along the
    constant-velocity target prediction and rotated by beta about the target,
    and a single-file column that follows the target's own recorded track (a
    path the target has just flown, so it is clear of obstacles) at the lags of
    :func:`column_lags`.  A blend s in [0, 1] goes from the column (0) to the
    nominal shape (1); in the target frame the along-track part blends with s^2
    and the lateral part with s, so the AUVs first drop back into line and then
    close in sideways, keeping their spacing on the way.

    Each step, :meth:`update` scores candidates, beta in [-90, 90] deg at s = 1
    and s in {0, .25, .5, .75} at beta = 0 (rotate or squeeze, never both: a
    rotated shape blended into the column can put two slots on one spot).  A
    candidate's cost: squared shortfalls of the clearance d_safe + obstacle
    margin + slot margin by any slot over ``lookahead_s``, and of d_safe +
    margin along each AUV's straight run to its slot (heavy), plus the distance
    from the nominal shape (a column is cheaper than flanking the target) and
    from the current (s, beta) (hysteresis).  The current (s, beta) then moves
    towards the best candidate along the "L" at ``rate_s`` per s and
    ``rate_beta`` rad/s, so slots never outrun the AUVs.
    """

    def __init__(self, n: int, cfg: MPCConfig, dt_env_s: float, rate_s: float = 0.12,
                 rate_beta: float = math.radians(6.0), lookahead_s: float = 12.0):
        self.cfg, self.n, self.dt = cfg, n, dt_env_s
        self.nominal = nominal_slots(n, cfg)
        self.lags = column_lags(self.nominal, cfg)
        # Rotate or squeeze, not both: a rotated formation blended into the (unrotated) column
        # can put two slots on one spot, so candidates and the state (s, beta) stay on the
        # "L" {s = 1} u {beta = 0}.
        b_grid = np.radians(np.arange(-90.0, 91.0, 10.0))
        s_grid = np.linspace(0.0, 0.75, 4)
        self.cand_s = np.concatenate([np.ones_like(b_grid), s_grid])
        self.cand_b = np.concatenate([b_grid, np.zeros_like(s_grid)])
        self.check_times = np.linspace(0.0, lookahead_s, 7)
        self.rate_s, self.rate_beta = rate_s, rate_beta

    def reset(self, world: WorldState, heading: float) -> None:
        self.s, self.beta = 1.0, 0.0
        self._track = [np.array(world.target_pos, float)]
        self._arc = [0.0]
        self._heading0 = heading

    def observe(self, world: WorldState) -> None:
        """Record the target's position (its track, for the column)."""
        p = np.array(world.target_pos, float)
        step = float(np.linalg.norm(p - self._track[-1]))
        if step > 1e-6:
            self._track.append(p)
            self._arc.append(self._arc[-1] + step)

    def _track_points(self, arc_query: np.ndarray, target_vel) -> np.ndarray:
        """Points (..., 2) of the target's track at arc lengths ``arc_query`` (m): the
        recorded track, before its start straight back along the first heading, beyond
        now the constant-velocity prediction."""
        arc, track = np.asarray(self._arc), np.asarray(self._track)
        q = np.asarray(arc_query, float)
        out = np.stack([np.interp(q, arc, track[:, 0]), np.interp(q, arc, track[:, 1])], axis=-1)
        h0 = np.array([math.cos(self._heading0), math.sin(self._heading0)])
        before = np.minimum(q, 0.0)[..., None]
        out = out + before * h0
        speed = max(float(np.hypot(*target_vel)), 1e-6)
        after = np.maximum(q - arc[-1], 0.0)[..., None]
        return out + after * np.asarray(target_vel) / speed

    def references(self, world: WorldState, heading: float, times, s=None, beta=None) -> np.ndarray:
        """Slot positions (C, n, T, 2), world frame, at ``times`` (T,) s from now for the
        candidates (s, beta) (arrays of C; default: the current pair, C = 1)."""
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
        # column: on the target's track, lags[i] behind where the target will be
        speed = float(np.hypot(*tv))
        col = self._track_points(self._arc[-1] + speed * times[None, :] - self.lags[:, None], tv)  # (n, T, 2)
        d = (nom - col[None]) @ R  # blend in the target frame
        d = np.stack([d[..., 0] * s[:, None, None] ** 2, d[..., 1] * s[:, None, None]], axis=-1)
        return col[None] + d @ R.T

    def update(self, world: WorldState, heading: float, obstacles: np.ndarray, auv_pos: np.ndarray) -> None:
        """Move (s, beta) one step towards the best candidate.

        obstacles (M, 3): the real ones; auv_pos (n, 2): the AUV flying each slot, in slot order.
        """
        cfg = self.cfg
        if not cfg.adapt_slots or len(obstacles) == 0:
            return
        pos = self.references(world, heading, self.check_times, self.cand_s, self.cand_b)  # (C, n, J, 2)

        def shortfall(points, need):  # squared clearance shortfalls, summed per candidate
            d = np.linalg.norm(points[..., None, :] - obstacles[:, :2], axis=-1) - obstacles[:, 2]
            return np.sum(np.maximum(need - d, 0.0) ** 2, axis=tuple(range(1, d.ndim)))

        need = cfg.d_safe_m + cfg.obstacle_margin_m
        viol = shortfall(pos, need + cfg.slot_margin_m)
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


# ============================================================ model and NLP
def prediction_model(cfg: MPCConfig, vehicle: VehicleParams, lowlevel: LowLevelParams):
    """(F, tau): F(x (6,), a (2,), c (2,)) -> x after cfg.dt_s (RK4 of the closed
    loop without saturation); tau(x, a) -> [X_n, N_nm] the unclipped controller.

    The rhs and controller are the sim2 ones (``make_rhs``, ``make_lowlevel``)
    on CasADi ops, with the clip removed: the saturation is a constraint
    (``thrust_limits``) or ignored.
    """
    ops = SimpleNamespace(**{**vars(CASADI_OPS), "clip": lambda x, lo, hi: x})
    rhs = make_rhs(vehicle, ops)
    ctrl = make_lowlevel(vehicle, lowlevel, ops)
    x, a, c = ca.SX.sym("x", NX), ca.SX.sym("a", NA), ca.SX.sym("c", 2)
    tau = ca.vertcat(*ctrl(x[3], x[4], x[5], a[0], a[1]))
    f = ca.Function("f_cl", [x, a, c], [ca.vertcat(*rhs(*[x[i] for i in range(NX)], tau[0], tau[1], c[0], c[1]))])
    h = cfg.dt_s / cfg.n_substeps
    xn = x
    for _ in range(cfg.n_substeps):
        k1 = f(xn, a, c)
        k2 = f(xn + 0.5 * h * k1, a, c)
        k3 = f(xn + 0.5 * h * k2, a, c)
        k4 = f(xn + h * k3, a, c)
        xn = xn + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return (ca.Function("F_mpc", [x, a, c], [xn], ["x", "a", "c"], ["x_next"]),
            ca.Function("tau", [x, a], [tau], ["x", "a"], ["tau"]))


class ShootingNLP:
    """The multiple-shooting NLP of ``n_veh`` AUVs, avoiding ``n_others`` AUVs
    whose predicted positions are parameters (distributed mode), built once.

    Parameters, in this order: x0 (n_veh, 6), a_prev (n_veh, 2), current (2,),
    ref_pos, ref_vel (n_veh, H, 2) the slot positions and velocities at
    k = 1..H (world frame), obstacles (n_veh, M, 3) (each AUV's nearest),
    others (n_others, H + 1, 2).
    """

    def __init__(self, cfg: MPCConfig, n_veh: int, n_others: int, vehicle: VehicleParams,
                 lowlevel: LowLevelParams):
        self.cfg, self.n_veh, self.n_others = cfg, n_veh, n_others
        H, M, dt = cfg.horizon, cfg.max_obstacles, cfg.dt_s
        F, tau = prediction_model(cfg, vehicle, lowlevel)
        pairs = list(itertools.combinations(range(n_veh), 2))
        self.n_slack = n_veh + len(pairs) + n_veh * n_others
        # ---- parameters (matrices are column-major: one column per AUV / obstacle)
        x0 = ca.SX.sym("x0", NX, n_veh)
        a_prev = ca.SX.sym("a_prev", NA, n_veh)
        cur = ca.SX.sym("current", 2)
        ref = ca.SX.sym("ref_pos", 2, H * n_veh)  # column i * H + k - 1: AUV i's slot at stage k
        ref_v = ca.SX.sym("ref_vel", 2, H * n_veh)
        obs = ca.SX.sym("obstacles", 3, M * n_veh)  # column i * M + j: AUV i's j-th nearest obstacle
        oth = ca.SX.sym("others", 2, (H + 1) * max(n_others, 1))
        params = [x0, a_prev, cur, ref, ref_v, obs] + ([oth] if n_others else [])
        # ---- decision variables, stage-wise: X_0 U_0 | X_1 U_1 S_1 | ... | X_H S_H
        X = [ca.SX.sym(f"X{k}", NX, n_veh) for k in range(H + 1)]
        U = [ca.SX.sym(f"U{k}", NA, n_veh) for k in range(H)]
        S = [None] + [ca.SX.sym(f"S{k}", self.n_slack) for k in range(1, H + 1)]
        w, lbw, ubw, kinds = [], [], [], []
        lo_a = np.tile([0.0, -cfg.w_max_radps], n_veh)
        hi_a = np.tile([cfg.v_max_mps, cfg.w_max_radps], n_veh)

        def add_var(v, lo, hi, kind):
            w.append(ca.vec(v))
            lbw.append(np.broadcast_to(lo, v.numel()))
            ubw.append(np.broadcast_to(hi, v.numel()))
            kinds.append((kind, v.numel()))

        for k in range(H + 1):
            add_var(X[k], -np.inf, np.inf, "X")
            if k < H:
                add_var(U[k], lo_a, hi_a, "U")  # input bounds: exact, as variable bounds
            if k >= 1:  # slacks: free (quadratic penalty) or >= 0 (with the exact L1 penalty)
                add_var(S[k], 0.0 if cfg.rho_l1 > 0 else -np.inf, np.inf, "S")
        # ---- cost: a sum of squared residuals (so a Gauss-Newton Hessian exists), + the optional L1 term
        res, J_lin = [], 0
        for k in range(1, H + 1):
            wk = cfg.w_pos * (cfg.w_terminal if k == H else 1.0)
            for i in range(n_veh):
                xi, j = X[k][:, i], i * H + k - 1
                res.append(math.sqrt(wk) * (xi[0:2] - ref[:, j]))  # to the formation slot
                c, s = ca.cos(xi[2]), ca.sin(xi[2])
                vel = ca.vertcat(c * xi[3] - s * xi[4], s * xi[3] + c * xi[4]) + cur  # over ground
                res.append(math.sqrt(cfg.w_vel) * (vel - ref_v[:, j]))  # moving as the slot moves
            res.append(math.sqrt(cfg.rho_l2) * S[k])
            J_lin += cfg.rho_l1 * ca.sum1(S[k])  # 0 by default (see the module docstring)
        for k in range(H):
            da = U[k] - (a_prev if k == 0 else U[k - 1])  # input rate; the first vs. the applied action
            res.append(ca.vec(ca.vertcat(math.sqrt(cfg.w_dv) * da[0, :], math.sqrt(cfg.w_dw) * da[1, :])))
        res = ca.vertcat(*res)
        J = ca.sumsqr(res) + J_lin
        # ---- constraints, stage-wise (gap, initial, then stage path constraints)
        g, lbg, ubg, eq = [], [], [], []

        def add_con(expr, lo, hi):
            expr = ca.vec(expr)
            g.append(expr)
            lbg.append(np.broadcast_to(lo, expr.numel()))
            ubg.append(np.broadcast_to(hi, expr.numel()))
            eq.extend([bool(np.all(np.asarray(lo) == np.asarray(hi)))] * expr.numel())

        d_obs = cfg.d_safe_m + cfg.obstacle_margin_m
        d_sep = cfg.d_sep_m + cfg.sep_margin_m
        ll = lowlevel
        for k in range(H + 1):
            if k < H:  # multiple shooting: close the gap to the next stage
                add_con(ca.horzcat(*[X[k + 1][:, i] - F(X[k][:, i], U[k][:, i], cur) for i in range(n_veh)]), 0, 0)
            if k == 0:
                add_con(X[0] - x0, 0, 0)
            if k < H and cfg.thrust_limits:  # what the thrusters can deliver for this command
                t = ca.horzcat(*[tau(X[k][:, i], U[k][:, i]) for i in range(n_veh)])
                add_con(t[0, :], ll.x_min_n, ll.x_max_n)
                add_con(t[1, :], -ll.n_max_nm, ll.n_max_nm)
            if k >= 1:
                p = X[k][0:2, :]
                # obstacle surface clearance (padding obstacles: far away, radius 0)
                for i in range(n_veh):
                    ob = obs[:, i * M:(i + 1) * M]
                    dist = ca.sqrt(ca.sum1((p[:, i] @ ca.DM.ones(1, M) - ob[0:2, :]) ** 2) + 1e-9)
                    add_con(dist.T - ob[2, :].T - d_obs + S[k][i], 0, np.inf)
                # inter-AUV separation, own pairs then against the others' predicted paths
                for n_pair, (i, j) in enumerate(pairs):
                    add_con(ca.norm_2(p[:, i] - p[:, j]) - d_sep + S[k][n_veh + n_pair], 0, np.inf)
                for i in range(n_veh):
                    for o in range(n_others):
                        q = oth[:, o * (H + 1) + k]
                        add_con(ca.norm_2(p[:, i] - q) - d_sep + S[k][n_veh + len(pairs) + i * n_others + o],
                                0, np.inf)
        self.w = ca.vertcat(*w)
        self.lbw, self.ubw = np.concatenate(lbw), np.concatenate(ubw)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.n_w, self.n_g = self.w.numel(), self.lbg.size
        p_all = ca.vertcat(*[ca.vec(q) for q in params])
        nlp = {"x": self.w, "f": J, "g": ca.vertcat(*g), "p": p_all}
        opts = _solver_options(cfg, eq)
        if cfg.solver == "sqpmethod":
            # Gauss-Newton Hessian 2 J_r^T J_r of the residuals: positive semidefinite by construction, so
            # every QP is convex without the heavy regularisation an indefinite exact Hessian needs
            # (tried: "regularize" crawls, "eigen-clip" fails in qrqp).
            Jr = ca.jacobian(res, self.w)
            lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self.n_g)
            opts["hess_lag"] = ca.Function("nlp_hess_l", [self.w, p_all, lam_f, lam_g],
                                           [lam_f * 2 * ca.mtimes(Jr.T, Jr)],
                                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        self.solver = ca.nlpsol("mpc", cfg.solver, nlp, opts)
        self.g_fun = ca.Function("g", [self.w, p_all], [nlp["g"]])
        # index maps from the stage-wise vector into X (H+1, n_veh, 6), U (H, n_veh, 2), S (H, ns)
        idx = np.arange(self.n_w)
        pos, parts = 0, {"X": [], "U": [], "S": []}
        for kind, n in kinds:
            parts[kind].append(idx[pos:pos + n])
            pos += n
        self.ix = np.stack(parts["X"]).reshape(H + 1, n_veh, NX)
        self.iu = np.stack(parts["U"]).reshape(H, n_veh, NA)
        self.i_s = np.stack(parts["S"]).reshape(H, self.n_slack)
        self.F = F

    def pack_params(self, x0, a_prev, current, ref_pos, ref_vel, obstacles, others=None):
        """Parameter vector from x0 (n_veh, 6), a_prev (n_veh, 2), current (2,), ref_pos and
        ref_vel (n_veh, H, 2), obstacles (n_veh, M, 3), others (n_others, H + 1, 2)."""
        parts = [x0, a_prev, current, ref_pos, ref_vel, obstacles]
        if self.n_others:
            parts.append(np.asarray(others, float).ravel())
        return np.concatenate([np.asarray(q, float).ravel() for q in parts])

    def violation(self, w, p) -> float:
        """Largest violation of any constraint or variable bound by w (inf if not finite)."""
        g = np.asarray(self.g_fun(w, p)).ravel()
        v = max(np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0),
                np.max(self.lbw - w, initial=0.0), np.max(w - self.ubw, initial=0.0))
        return float(v) if np.isfinite(v) and np.all(np.isfinite(g)) else math.inf

    def solve(self, w0, p, lam_x0=None, lam_g0=None):
        """Returns (status, w (n_w,), lam_x, lam_g, iterations); status "converged", "feasible"
        (iteration limit hit, but no constraint violated by more than accept_violation) or "failed"."""
        kw = dict(x0=w0, p=p, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        if lam_x0 is not None:
            kw.update(lam_x0=lam_x0, lam_g0=lam_g0)
        res = self.solver(**kw)
        try:
            stats = self.solver.stats()
        except RuntimeError:  # casadi cannot always report stats of an aborted solve
            stats = {}
        w = np.asarray(res["x"]).ravel()
        viol = self.violation(w, p) if np.all(np.isfinite(w)) else math.inf
        if stats.get("success", False) and viol <= self.cfg.accept_violation:
            status = "converged"
        elif viol <= self.cfg.accept_violation:
            status = "feasible"
        else:
            status = "failed"
        return (status, w, np.asarray(res["lam_x"]).ravel(), np.asarray(res["lam_g"]).ravel(),
                int(stats.get("iter_count", -1)))

    def unpack(self, w):
        """(X (n_veh, H+1, 6), U (n_veh, H, 2), S (H, n_slack)) from a solution vector."""
        return w[self.ix].transpose(1, 0, 2), w[self.iu].transpose(1, 0, 2), w[self.i_s]

    def pack(self, X, U, S):
        w = np.zeros(self.n_w)
        w[self.ix] = X.transpose(1, 0, 2)
        w[self.iu] = U.transpose(1, 0, 2)
        w[self.i_s] = S
        return w


def _solver_options(cfg: MPCConfig, equality: list[bool]) -> dict:
    # failures are counted, not printed; a line-search trial point may evaluate to inf
    quiet = {"print_time": False, "error_on_fail": False, "show_eval_warnings": False}
    if cfg.solver == "sqpmethod":
        qp_opts = {"error_on_fail": False}
        if cfg.qpsol == "qrqp":
            # a QP that has not converged in 100 active-set changes is cycling: give up on it
            qp_opts.update(print_iter=False, print_header=False, print_info=False, max_iter=100)
        return {**quiet, "qpsol": cfg.qpsol, "qpsol_options": qp_opts, "max_iter": cfg.max_iter,
                "tol_pr": cfg.tol_pr, "tol_du": cfg.tol_du,
                "print_header": False, "print_iteration": False, "print_status": False,
                "hessian_approximation": "exact",  # i.e. the hess_lag given: Gauss-Newton
                "max_iter_ls": 8}  # 3 (the default) let the SQP zig-zag between infeasible iterates (measured)
    if cfg.solver == "ipopt":
        return {**quiet, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": cfg.max_iter,
                "ipopt.tol": cfg.tol_du, "ipopt.constr_viol_tol": cfg.tol_pr,
                # warm start from the shifted plan and its duals, with a small barrier
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6}
    # fatrop: the stage-wise order of variables and constraints lets it detect the OCP structure
    return {**quiet, "structure_detection": "auto", "equality": equality,
            "fatrop": {"print_level": 0, "max_iter": cfg.max_iter, "tol": cfg.tol_du,
                       "constr_viol_tol": cfg.tol_pr, "mu_init": 1e-2}}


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
    ``solve_times`` (s), ``failures`` (0/1).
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
        if (cfg.v_max_mps, cfg.w_max_radps) != (ec.v_max_mps, ec.w_max_radps):
            raise ValueError(f"MPCConfig v_max_mps, w_max_radps = {cfg.v_max_mps}, {cfg.w_max_radps} must match the "
                             f"env's action box {ec.v_max_mps}, {ec.w_max_radps}")
        n = env.n_agents
        self.n, self.dt_env = n, float(ec.dt_s)
        key = (n, ec.vehicle, ec.lowlevel)
        if key != self._key:  # the NLP is built once per team size and vehicle
            n_veh, n_oth = (n, 0) if cfg.mode == "centralized" else (1, n - 1)
            self._nlp = ShootingNLP(cfg, n_veh, n_oth, ec.vehicle, ec.lowlevel)
            self._key = key
        world = env.world()
        self._heading = self._target_heading(world, float(np.mean(world.auv_state[:, 2])))
        self.formation = FormationPlanner(n, cfg, self.dt_env)
        self.formation.reset(world, self._heading)
        self._assign_slots(world)
        self._plans: list[_Plan | None] = [None] * (1 if cfg.mode == "centralized" else n)
        self._a_prev = np.zeros((n, NA))
        self._t = 0
        self.failures: list[int] = []
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self.statuses: list[str] = []
        self.plan_X = self.plan_U = self.plan_S = None
        self.last_ok = False

    def _assign_slots(self, world: WorldState) -> None:
        """AUV i flies slot perm[i]: the assignment with the least total squared distance at the start."""
        from scipy.optimize import linear_sum_assignment
        c, s = math.cos(self._heading), math.sin(self._heading)
        slots = world.target_pos + self.formation.nominal @ np.array([[c, s], [-s, c]])
        cost = np.sum((world.auv_state[:, None, :2] - slots[None]) ** 2, axis=-1)
        _, self.perm = linear_sum_assignment(cost)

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
        cfg = self.config
        self._heading = self._target_heading(world, self._heading)
        obstacles = self._obstacles(world)
        real = np.asarray(world.obstacles, float).reshape(-1, 3)
        self.formation.observe(world)
        by_slot = np.empty((self.n, 2))
        by_slot[self.perm] = world.auv_state[:, :2]
        self.formation.update(world, self._heading, real, by_slot)
        # slot positions at stages 0..H+1 (rows: AUVs), velocities by central differences
        H, dt = cfg.horizon, cfg.dt_s
        P = self.formation.references(world, self._heading, dt * np.arange(H + 2))[0][self.perm]
        refs = (P[:, 1:H + 1], (P[:, 2:] - P[:, :H]) / (2 * dt))
        x0 = np.array(world.auv_state, float)
        poison = self._t in cfg.fail_on_steps  # tests: feed the solver a NaN state, a real failure
        frac = self.dt_env / cfg.dt_s
        t0 = time.perf_counter()
        if cfg.mode == "centralized":
            ok = self._solve(0, range(self.n), x0, world, refs, obstacles, None, frac, poison)
        else:
            # Jacobi iteration: every AUV sees the others' previous plans, shifted to now.
            others_all = self._predicted_positions(world, frac)
            ok = True
            for i in range(self.n):
                rest = [j for j in range(self.n) if j != i]
                ok &= self._solve(i, [i], x0, world, refs, obstacles, others_all[rest], frac, poison)
        self.solve_times.append(time.perf_counter() - t0)
        self.failures.append(0 if ok else 1)
        self.last_ok = ok
        plans = self._plans
        self.plan_X = np.concatenate([p.X for p in plans])
        self.plan_U = np.concatenate([p.U for p in plans])
        self.plan_S = np.concatenate([p.S for p in plans], axis=1)
        act = np.clip(self.plan_U[:, 0], [0.0, -cfg.w_max_radps], [cfg.v_max_mps, cfg.w_max_radps])
        self._a_prev = act
        self._t += 1
        return act

    def _predicted_positions(self, world: WorldState, frac: float) -> np.ndarray:
        """(N, H+1, 2) each AUV's positions over the horizon: its last plan, shifted to now,
        or constant over-ground velocity when it has none."""
        H, dt = self.config.horizon, self.config.dt_s
        out = world.auv_state[:, None, :2] + np.arange(H + 1)[None, :, None] * dt * world.auv_vel_xy[:, None, :]
        for i, p in enumerate(self._plans):
            if p is not None:
                out[i] = _shift(p.X[0], frac, axis=0)[:, :2]
        return out

    def _solve(self, slot_idx: int, auvs, x0, world, refs, obstacles, others, frac, poison=False) -> bool:
        """Solve the NLP of the AUVs ``auvs`` (slot references ``refs`` = (pos, vel), each (N, H, 2))
        and store the plan in self._plans[slot_idx]; True if it solved (or left a feasible iterate)."""
        nlp, cfg = self._nlp, self.config
        auvs = list(auvs)
        prev = self._plans[slot_idx]
        guess = self._warm_start(prev, x0[auvs], world, frac) if prev is not None else self._cold_start(x0[auvs], world)
        p = nlp.pack_params(np.full_like(x0[auvs], np.nan) if poison else x0[auvs], self._a_prev[auvs],
                            world.current_xy, refs[0][auvs], refs[1][auvs], obstacles[auvs], others)
        status, iters = "failed", 0
        w0, lam = nlp.pack(*guess), ((prev.lam_x, prev.lam_g) if prev is not None else ())
        try:
            # a cold start may need more iterations than one step allows: continue from the iterate
            for _ in range(1 if prev is not None else max(cfg.cold_start_solves, 1)):
                status, w, lam_x, lam_g, it = nlp.solve(w0, p, *lam)
                iters += it
                if status == "converged" or not np.all(np.isfinite(w)):
                    break
                w0, lam = w, (lam_x, lam_g)
        except Exception:  # noqa: BLE001 - a solver error must never stop a rollout
            status = "failed"
        ok = status != "failed"
        self.statuses.append(status)
        if ok:
            X, U, S = nlp.unpack(w)
            self._plans[slot_idx] = _Plan(X, np.clip(U, [0.0, -cfg.w_max_radps], [cfg.v_max_mps, cfg.w_max_radps]),
                                          S, lam_x, lam_g)
        elif prev is not None:
            # Fly the previous plan, shifted by one env step (it already starts from the true state).
            self._plans[slot_idx] = _Plan(*guess, None, None)
        else:
            self._plans[slot_idx] = _Plan(*self._cold_start(x0[auvs], world), None, None)
        self.iterations.append(iters)
        return ok

    def _warm_start(self, prev: _Plan, x0, world, frac):
        """The previous plan shifted by one env step (frac of an interval), starting at the true state."""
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
                U[i, k] = [min(v_t, cfg.v_max_mps), np.clip(1.5 * err, -cfg.w_max_radps, cfg.w_max_radps)]
                X[i, k + 1] = np.asarray(nlp.F(X[i, k], U[i, k], world.current_xy)).ravel()
        return X, U, np.zeros((H, nlp.n_slack))

    # ---------------------------------------------------------- extras
    def episode_extras(self) -> dict[str, np.ndarray]:
        """Per env step: ``solver_failures`` (T,) 0/1 and ``solve_time_s`` (T,) (all N solves in
        distributed mode)."""
        return {"solver_failures": np.asarray(self.failures, dtype=np.int64),
                "solve_time_s": np.asarray(self.solve_times, dtype=float)}
