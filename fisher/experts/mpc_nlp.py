"""The MPC expert's optimal control problem: prediction model, NLP, solver (CasADi).

:class:`ShootingNLP` is the multiple-shooting NLP of :mod:`fisher.experts.mpc`
(the module docstring there states it), built once per team size, vehicle
and action box; per control step only its parameters change.  This module
knows nothing of formations or episodes: it turns (x0, the previous action,
the current, slot references, obstacles, the other AUVs' paths) into a plan.

Solving in real time.  :meth:`ShootingNLP.solve` takes an absolute deadline
(``time.perf_counter()`` seconds).  ipopt and sqpmethod call an iteration
callback after every iteration; it stops the solver once the next iteration,
as long as the longest one so far, would end past the deadline (an iteration
is not interruptible, so the bound is kept by not starting one that would
break it; an iteration far longer than the earlier ones can still overrun:
sqpmethod's QP, up to 100 active-set changes, once took 35 ms at N = 4).
The iterate reached is then returned like one at the iteration limit: flown if
feasible, otherwise the caller's fallback.  fatrop does not call the callback:
only its iteration limit bounds it.

Hessian.  ipopt uses the exact Hessian of the Lagrangian by default
(``hessian="exact"``).  The cost is a sum of squared residuals r(w), so a
Gauss-Newton Hessian 2 J_r^T J_r exists (``hessian="gauss-newton"``; always
used by sqpmethod: positive semidefinite by construction, so every QP is
convex without the heavy regularisation an indefinite exact Hessian needs;
tried: "regularize" crawls, "eigen-clip" fails in qrqp).  For ipopt it is
cheaper per iteration but ignores the curvature of the shooting gaps and of
the clearance constraints, and where the formation squeezes through a gap
(scenario 3, N = 4) it needed 15 iterations where the exact Hessian needs 2
(measured, CPU time: 45 vs 12 ms per solve over those 100 steps; over the
whole episode 11.4 vs 12.8 ms): not worth it.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from fisher.dynamics.fossen import CASADI_OPS, make_lowlevel, make_rhs
from fisher.dynamics.params import LowLevelParams, VehicleParams

if TYPE_CHECKING:  # the config is the policy's; the NLP reads its problem and solver fields
    from fisher.experts.mpc import MPCConfig

SOLVERS = ("ipopt", "sqpmethod", "fatrop")
NX = 6  # per-AUV state [x, y, psi, u, v, r]
NA = 2  # per-AUV input [v_des, w_des]
# Return statuses of a solver stopped by the deadline (our callback; ipopt's own wall-time limit).
_STOPPED = ("User_Requested_Stop", "Maximum_WallTime_Exceeded")


# ========================================================== prediction model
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


# ============================================================== deadline
class _Deadline(ca.Callback):
    """Iteration callback that stops the solver before it would overrun ``deadline``
    (perf_counter seconds; None: never).  ``stopped`` tells whether it did."""

    def __init__(self, n_w: int, n_g: int, n_p: int):
        ca.Callback.__init__(self)
        self._sizes = {"x": n_w, "lam_x": n_w, "g": n_g, "lam_g": n_g, "lam_p": n_p, "f": 1}
        self.deadline: float | None = None
        self.stopped = False
        self._last = self._longest = 0.0
        self.construct("mpc_deadline", {})

    def arm(self, deadline: float | None) -> None:
        self.deadline, self.stopped, self._last, self._longest = deadline, False, time.perf_counter(), 0.0

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = self._sizes.get(ca.nlpsol_out(i), 0)
        return ca.Sparsity.dense(n, 1) if n else ca.Sparsity(0, 0)

    def eval(self, arg):
        if self.deadline is None:
            return [0]
        now = time.perf_counter()
        self._longest = max(self._longest, now - self._last)
        self._last = now
        # Stop if one more iteration as long as the longest so far would end past the deadline
        # (the longest, not the last: an SQP iteration whose QP changes many active sets, or an
        # ipopt one with inertia corrections, takes several times a plain one).
        self.stopped = now + self._longest > self.deadline
        return [1 if self.stopped else 0]


# =================================================================== NLP
@dataclass
class SolveResult:
    """One solve: ``status`` "converged", "feasible" (stopped at the iteration limit or
    the deadline, but no constraint violated by more than accept_violation) or
    "failed"; the iterate ``w`` (n_w,) and duals; ``iterations``; ``stopped`` whether
    the deadline stopped it; ``return_status`` the solver's own word; ``time_s`` the
    solve's wall-clock time."""

    status: str
    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    iterations: int
    stopped: bool
    return_status: str
    time_s: float


class ShootingNLP:
    """The multiple-shooting NLP of ``n_veh`` AUVs, avoiding ``n_others`` AUVs
    whose predicted positions are parameters (distributed mode), built once.

    Inputs are bounded by the action box ``v_max_mps``, ``w_max_radps`` (the
    env's limits).  Parameters, in this order: x0 (n_veh, 6), a_prev (n_veh, 2),
    current (2,), ref_pos, ref_vel (n_veh, H, 2) the slot positions and
    velocities at k = 1..H (world frame), obstacles (n_veh, M, 3) (each AUV's
    nearest), others (n_others, H + 1, 2).  Decision variables stage-wise:
    X_0 U_0 | X_1 U_1 S_1 | ... | X_H S_H (the order fatrop's structure
    detection needs).
    """

    def __init__(self, cfg: MPCConfig, n_veh: int, n_others: int, vehicle: VehicleParams,
                 lowlevel: LowLevelParams, v_max_mps: float, w_max_radps: float):
        self.cfg, self.n_veh, self.n_others = cfg, n_veh, n_others
        self.v_max_mps, self.w_max_radps = float(v_max_mps), float(w_max_radps)
        H, M = cfg.horizon, cfg.max_obstacles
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
        self.a_lo = np.array([0.0, -self.w_max_radps])
        self.a_hi = np.array([self.v_max_mps, self.w_max_radps])

        def add_var(v, lo, hi, kind):
            w.append(ca.vec(v))
            lbw.append(np.broadcast_to(lo, v.numel()))
            ubw.append(np.broadcast_to(hi, v.numel()))
            kinds.append((kind, v.numel()))

        for k in range(H + 1):
            add_var(X[k], -np.inf, np.inf, "X")
            if k < H:
                add_var(U[k], np.tile(self.a_lo, n_veh), np.tile(self.a_hi, n_veh), "U")  # exact, as bounds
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
            J_lin += cfg.rho_l1 * ca.sum1(S[k])  # 0 by default (see the mpc module docstring)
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
        hessian = cfg.hessian if cfg.solver == "ipopt" else "gauss-newton"
        if cfg.solver in ("sqpmethod", "ipopt") and hessian != "exact":
            Jr = ca.jacobian(res, self.w)
            lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self.n_g)
            hess = lam_f * 2 * ca.mtimes(Jr.T, Jr)
            if cfg.solver == "ipopt":
                hess = ca.triu(hess)  # ipopt takes the upper triangle
            opts["hess_lag"] = ca.Function("nlp_hess_l", [self.w, p_all, lam_f, lam_g], [hess],
                                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        if cfg.solver in ("sqpmethod", "ipopt"):
            self._deadline = _Deadline(self.n_w, self.n_g, p_all.numel())
            opts["iteration_callback"] = self._deadline
        else:
            self._deadline = None  # fatrop never calls an iteration callback: max_iter alone bounds it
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

    def violation(self, w, p, g=None) -> float:
        """Largest violation of any constraint or variable bound by w (inf if not finite);
        ``g`` the constraint values at w if known (else evaluated)."""
        g = np.asarray(self.g_fun(w, p) if g is None else g).ravel()
        v = max(np.max(self.lbg - g, initial=0.0), np.max(g - self.ubg, initial=0.0),
                np.max(self.lbw - w, initial=0.0), np.max(w - self.ubw, initial=0.0))
        return float(v) if np.isfinite(v) and np.all(np.isfinite(g)) else math.inf

    def solve(self, w0, p, lam_x0=None, lam_g0=None, deadline: float | None = None) -> SolveResult:
        """Solve from the guess w0 (n_w,) (and duals, if given) for the parameters p; stop
        before ``deadline`` (perf_counter s; None: only the iteration limit).  Never raises
        for a solver failure: that is status "failed"."""
        kw = dict(x0=w0, p=p, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        if lam_x0 is not None:
            kw.update(lam_x0=lam_x0, lam_g0=lam_g0)
        t0 = time.perf_counter()
        if self._deadline is not None:
            self._deadline.arm(deadline)
        res = self.solver(**kw)
        elapsed = time.perf_counter() - t0
        try:
            stats = self.solver.stats()
        except RuntimeError:  # casadi cannot always report stats of an aborted solve
            stats = {}
        w = np.asarray(res["x"]).ravel()
        # After a success, the solver's own g at its iterate (a second evaluation would be 5 % of
        # a step at N = 4); otherwise g is evaluated afresh: a solver that gave up at the start
        # (e.g. on a NaN parameter) may return g = 0, which would pass for feasible.
        g = res["g"] if stats.get("success", False) else None
        viol = self.violation(w, p, g) if np.all(np.isfinite(w)) else math.inf
        return_status = str(stats.get("return_status", "unknown"))
        stopped = bool(self._deadline is not None and self._deadline.stopped) or return_status in _STOPPED
        if stats.get("success", False) and viol <= self.cfg.accept_violation:
            status = "converged"
        elif viol <= self.cfg.accept_violation:
            status = "feasible"
        else:
            status = "failed"
        return SolveResult(status, w, np.asarray(res["lam_x"]).ravel(), np.asarray(res["lam_g"]).ravel(),
                           int(stats.get("iter_count", -1)), stopped, return_status, elapsed)

    def unpack(self, w):
        """(X (n_veh, H+1, 6), U (n_veh, H, 2), S (H, n_slack)) from a solution vector."""
        return w[self.ix].transpose(1, 0, 2), w[self.iu].transpose(1, 0, 2), w[self.i_s]

    def pack(self, X, U, S):
        """Solution vector (n_w,) from X (n_veh, H+1, 6), U (n_veh, H, 2), S (H, n_slack)."""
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
        opts = {**quiet, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": cfg.max_iter,
                "ipopt.tol": cfg.tol_du, "ipopt.constr_viol_tol": cfg.tol_pr,
                # warm start from the shifted plan and its duals, with a small barrier
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                # MUMPS's own scaling of the KKT matrix costs ~20 % of a solve here and is not
                # needed: the variables are in m, m/s and rad, all O(1) to O(100) (measured on
                # scenarios 3 and 4, N = 4: same iterations, 13.5 -> 11.1 ms CPU per solve)
                "ipopt.mumps_scaling": 0, "ipopt.mumps_permuting_scaling": 0}
        if cfg.acceptable_tol_du is not None:
            # Stop at the first iterate within these looser tolerances: the next step re-solves
            # from it anyway (real-time iteration), and this halves the iterations (measured).
            opts.update({"ipopt.acceptable_tol": cfg.acceptable_tol_du, "ipopt.acceptable_iter": 1,
                         "ipopt.acceptable_constr_viol_tol": cfg.acceptable_tol_pr})
        return opts
    # fatrop: the stage-wise order of variables and constraints lets it detect the OCP structure
    return {**quiet, "structure_detection": "auto", "equality": equality,
            "fatrop": {"print_level": 0, "max_iter": cfg.max_iter, "tol": cfg.tol_du,
                       "constr_viol_tol": cfg.tol_pr, "mu_init": 1e-2}}
