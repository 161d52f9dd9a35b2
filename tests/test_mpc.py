"""The MPC expert (fisher.experts.mpc) in sim2.

- N = 2, scenarios 1-4, full episodes: no collision (the episode reaches its
  time limit), danger time 0, and the paper's expert figures (E(min-distance)
  within 1 m of 12 m, consistency within 3 % of 100.1).  Scenario 4 also checks
  the MPC's own plan at every step against its constraints.
- N = 4, scenarios 1-4, full episodes: the same (consistency within 3 % of
  200.2).  These four take about 2 of the file's ~3 minutes (2 cores).
- Without slot adaptation the constraints alone keep the team out of the
  danger zone (scenario 3).
- Real time: every step's planning stays inside the control period (the N = 4
  episodes), the deadline stops a solve before an iteration that would overrun
  it, and a team planning under a tiny budget still flies.
- A forced solver failure is survived and counted; distributed mode; the
  solver choice (sqpmethod, fatrop); the env's action box is the one planned
  with; configuration errors; the NLP is built once.
"""
import dataclasses
import functools
import time
from itertools import combinations

import casadi as ca
import numpy as np
import pytest

from fisher import make_env
from fisher.eval.metrics import metrics
from fisher.data.rollout import rollout
from fisher.experts.formation import RotateSqueezePlanner
from fisher.experts.mpc import MPCConfig, MPCPolicy
from fisher.experts.mpc_nlp import ShootingNLP
from fisher.sim.batch import WorldState
from fisher.sim.connectivity import algebraic_connectivity
from fisher.sim.scenarios import get_scenario

PAPER_CONSISTENCY = {2: 100.1, 3: 150.2, 4: 200.2}


@functools.lru_cache(maxsize=None)
def _policy(n: int, **kw) -> MPCPolicy:
    # One policy (one built NLP) per team size and configuration, shared by the tests:
    # building costs 2-3 s.
    return MPCPolicy(MPCConfig(**kw))


# The expert's figures are checked on iteration limits alone (no real-time deadline), so that they do
# not depend on the machine's load: under a load of 5 on 2 cores, deadline-cut solves once ended
# the N = 4 scenario-4 episode in a collision.  The deadline itself is tested in "real time" below
# and flown over whole episodes in benchmarks/test_bench_mpc.py.
FIGURES = {"solve_time_fraction": None}


def _shortened(name: str, duration_s: float):
    return dataclasses.replace(get_scenario(name), name=f"{name}-first-{duration_s:g}s", duration_s=duration_s)


class PlanChecker:
    """Wraps an MPCPolicy; after every act() checks the returned plan against the
    MPC's own constraints and records the worst violations.  The shooting gaps
    and soft constraints are checked on solved plans (a failed step flies an
    interpolated, shifted plan); bounds, start state and the danger zone always."""

    def __init__(self, policy: MPCPolicy):
        self.policy, self.name = policy, policy.name
        self.worst = {}

    def reset(self, env):
        self.policy.reset(env)
        self.limits = env.config.limits
        self.worst = dict(input=0.0, start=0.0, dynamics=0.0, obstacle=0.0, separation=0.0, danger=0.0, slack=0.0,
                          off_L=0.0)

    def act(self, obs, world):
        pol, cfg = self.policy, self.policy.config
        a = pol.act(obs, world)
        X, U, S = pol.plan_X, pol.plan_U, pol.plan_S  # (N, H+1, 6), (N, H, 2), (H, n_slack)
        n = len(X)
        w = self.worst
        # input bounds: exactly, for every planned input and for the action
        lim = self.limits  # the env's box, not the policy's copy of it
        lo, hi = np.array([0.0, -lim.w_max_radps]), np.array([lim.v_max_mps, lim.w_max_radps])
        w["input"] = max(w["input"], float(np.max(np.maximum(lo - U, 0) + np.maximum(U - hi, 0))),
                         float(np.max(np.maximum(lo - a, 0) + np.maximum(a - hi, 0))))
        # the plan starts at the true state and is a trajectory of the prediction model
        w["start"] = max(w["start"], float(np.max(np.abs(X[:, 0] - world.auv_state))))
        if pol.last_ok:
            H = cfg.horizon
            F = pol._nlp.F.map(n * H)  # all N x H shooting intervals in one call
            xs, us = X[:, :-1].reshape(-1, 6).T, U.reshape(-1, 2).T
            x_next = np.asarray(F(xs, us, np.tile(world.current_xy[:, None], n * H))).T.reshape(n, H, 6)
            w["dynamics"] = max(w["dynamics"], float(np.max(np.abs(X[:, 1:] - x_next))))
        # obstacle SURFACE clearance and separation at stages 1..H, with the plan's slacks
        p = X[:, 1:, :2]  # (N, H, 2)
        ob = np.asarray(world.obstacles).reshape(-1, 3)
        need_o = cfg.d_safe_m + cfg.obstacle_margin_m
        if len(ob):
            clear = (np.linalg.norm(p[:, :, None] - ob[:, :2], axis=-1) - ob[:, 2]).min(-1)  # (N, H)
            # the obstacle slack of AUV i: entry i (one NLP), or entry 0 of AUV i's own NLP
            slack = S[:, :n].T if cfg.mode == "centralized" else S[:, ::pol._nlp.n_slack].T
            if pol.last_ok:
                w["obstacle"] = max(w["obstacle"], float(np.max(need_o - slack - clear)))
            w["danger"] = max(w["danger"], float(np.max(cfg.d_safe_m - clear)))
        need_s = cfg.d_sep_m + cfg.sep_margin_m
        if cfg.mode == "centralized" and pol.last_ok:
            for m, (i, j) in enumerate(combinations(range(n), 2)):
                d = np.linalg.norm(p[i] - p[j], axis=-1)
                w["separation"] = max(w["separation"], float(np.max(need_s - S[:, n + m] - d)))
        w["slack"] = max(w["slack"], float(np.abs(S).max()))
        # the formation planner only rotates or squeezes, never both (see RotateSqueezePlanner)
        f = pol.formation
        w["off_L"] = max(w["off_L"], min(1.0 - f.s, abs(f.beta)))
        return a

    def episode_extras(self):
        return self.policy.episode_extras()


@functools.lru_cache(maxsize=None)
def _episode(scenario: str, n: int, check: bool = False, duration_s: float | None = None, **kw):
    sc = scenario if duration_s is None else _shortened(scenario, duration_s)
    pol = _policy(n, **kw)
    runner = PlanChecker(pol) if check else pol
    rec = rollout(make_env(sc, n, sim="sim2"), runner, seed=0)
    return rec, (dict(runner.worst) if check else None)


# ------------------------------------------------------------ formation
def _planner(n: int, cfg: MPCConfig = MPCConfig()) -> RotateSqueezePlanner:
    # the policy's own planner, as MPCPolicy.reset builds it
    return RotateSqueezePlanner(n, 0.08, d_min_m=cfg.d_min_m, clearance_m=cfg.d_safe_m + cfg.obstacle_margin_m,
                                slot_margin_m=cfg.slot_margin_m, column_min_gap_m=cfg.d_sep_m + cfg.sep_margin_m + 0.5,
                                pair_spacing_m=cfg.pair_spacing_m)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_nominal_formation_puts_the_front_row_at_d_min_with_the_paper_consistency(n):
    slots = _planner(n).nominal  # target at the origin, heading +x
    dist = np.linalg.norm(slots, axis=1)
    assert dist.min() == pytest.approx(12.0)
    assert np.all(slots[:, 0] < 0)  # all behind the target
    pair = [np.linalg.norm(slots[i] - slots[j]) for i, j in combinations(range(n), 2)]
    assert min(pair) >= 11.75  # the square's side; 14.02 m for N = 2, 3
    assert float(algebraic_connectivity(slots)) == pytest.approx(PAPER_CONSISTENCY[n], rel=0.005)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_column_and_blends_keep_the_auvs_apart(n):
    cfg = MPCConfig()
    planner = _planner(n, cfg)
    lags = planner.lags
    assert sorted(lags)[0] == pytest.approx(cfg.d_min_m)
    # wider than the lambda-matched column (6.47 m for N = 4) where separation needs it
    assert np.min(np.diff(np.sort(lags))) >= cfg.d_sep_m + cfg.sep_margin_m
    world = WorldState(0.0, 0, np.zeros((n, 6)), np.zeros((n, 2)), np.zeros(2), np.array([1.2, 0.0]),
                       np.zeros((0, 3)), np.zeros(2))
    planner.reset(world, 0.0)
    # every shape the planner can hold: rotations of the nominal one, blends into the column
    beta = np.radians(np.linspace(-90.0, 90.0, 37))
    s = np.concatenate([np.ones_like(beta), np.linspace(0.0, 1.0, 41)])
    beta = np.concatenate([beta, np.zeros(41)])
    ref = planner.references(world, 0.0, [0.0], s, beta)[:, :, 0]  # (C, n, 2)
    for i, j in combinations(range(n), 2):
        assert np.min(np.linalg.norm(ref[:, i] - ref[:, j], axis=-1)) >= cfg.d_sep_m


# ------------------------------------------------------------- episodes
@pytest.mark.parametrize("scenario", ["1", "2", "3", "4"])
def test_n2_full_episodes_meet_the_expert_figures(scenario):
    rec, worst = _episode(scenario, 2, check=(scenario == "4"), **FIGURES)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit"  # no collision, target never lost
    assert m["danger_time_s"] == 0.0
    assert abs(m["min_distance_mean"] - 12.0) <= 1.0
    assert abs(m["consistency_mean"] / PAPER_CONSISTENCY[2] - 1.0) <= 0.03
    fails, stopped = rec.extras["solver_failures"], rec.extras["solver_stopped"]
    assert fails.shape == (rec.n_steps,) and rec.extras["solve_time_s"].shape == (rec.n_steps,)
    assert fails.sum() == 0 and stopped.sum() == 0  # no deadline: every solve converges in its iteration limits


def test_the_plan_respects_its_constraints_at_every_step_of_scenario_4():
    # Scenario 4, N = 2, the whole episode (round the obstacle and through the gap).
    _, worst = _episode("4", 2, check=True, **FIGURES)
    assert worst["input"] == 0.0  # input bounds hold exactly
    assert worst["start"] <= 1e-9  # the plan starts at the true state
    tol = MPCConfig().accept_violation  # solver tolerance on an accepted plan
    assert worst["dynamics"] <= tol
    assert worst["obstacle"] <= tol  # clearance >= d_safe + margin - slack
    assert worst["separation"] <= tol  # separation >= d_sep + margin - slack
    assert worst["danger"] <= 0.0  # and no plan ever enters the danger zone
    assert worst["slack"] < MPCConfig().sep_margin_m  # constraints give way by far less than the margins
    assert worst["off_L"] == 0.0


@pytest.mark.parametrize("scenario", ["1", "2", "3", "4"])
def test_n4_full_episodes_meet_the_expert_figures(scenario):
    rec, _ = _episode(scenario, 4, **FIGURES)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit"
    assert m["danger_time_s"] == 0.0
    assert abs(m["min_distance_mean"] - 12.0) <= 1.0
    assert abs(m["consistency_mean"] / PAPER_CONSISTENCY[4] - 1.0) <= 0.03
    fails, stopped = rec.extras["solver_failures"], rec.extras["solver_stopped"]
    assert fails.sum() == 0 and stopped.sum() == 0


def test_the_constraints_alone_keep_the_team_out_of_the_danger_zone():
    # Without slot adaptation the nominal slots of scenario 3 run into the danger zone round
    # the obstacles and the gap: only the MPC constraints keep the AUVs out.
    rec, worst = _episode("3", 2, check=True, adapt_slots=False, **FIGURES)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit"
    assert m["danger_time_s"] == 0.0 and worst["danger"] <= 0.0
    assert m["min_obstacle_distance"] >= 8.0
    # ... at a price in formation keeping, which the adaptive slots avoid
    adaptive = metrics(_episode("3", 2, **FIGURES)[0])
    assert m["min_distance_std"] > 2 * adaptive["min_distance_std"]


# ------------------------------------------------------------ real time
def test_the_deadline_stops_the_solver_before_an_iteration_would_overrun_it(monkeypatch):
    # A real N = 4 problem from scenario 4, solved from the safe default plan (a cold start:
    # it needs far more iterations than a warm-started step).
    pol = _policy(4)
    env = make_env(_shortened("4", 1.0), 4, sim="sim2")
    rollout(env, pol, seed=0)
    nlp, world, seen = pol._nlp, env.world(), []
    solve = nlp.solve
    monkeypatch.setattr(nlp, "solve", lambda w0, p, *a, **k: seen.append(p) or solve(w0, p, *a, **k))
    pol.act(None, world)
    p = seen[-1]
    w0 = nlp.pack(*pol._cold_start(world.auv_state, world))
    free = nlp.solve(w0, p)
    assert free.iterations >= 5 and not free.stopped  # without a deadline: it iterates to the end
    # A deadline already past: the callback stops it at its first call, before any iteration.
    r = nlp.solve(w0, p, deadline=time.perf_counter() - 1.0)
    assert r.stopped and r.return_status == "User_Requested_Stop" and r.iterations == 0
    assert r.status == "failed"  # the cold-start guess is not feasible: the caller falls back
    # A deadline a third of the free solve's time away: it stops before the free solve's end.
    # (How many iterations fit before it is the machine's speed and load: a loaded CI machine
    # fitted none of the two it fits when idle, so the count is not asserted.)
    r = nlp.solve(w0, p, deadline=time.perf_counter() + free.time_s / 3)
    assert r.stopped and r.iterations < free.iterations


def test_a_tiny_budget_cuts_solves_short_and_the_team_still_flies():
    # 5 % of the control period (4 ms) is about one ipopt iteration at N = 4: the deadline
    # stops many solves, their feasible iterates (or the shifted plan) are flown.
    rec, worst = _episode("1", 4, check=True, duration_s=10.0, solve_time_fraction=0.05)
    stopped = rec.extras["solver_stopped"]
    assert stopped.sum() >= 0.1 * rec.n_steps
    assert rec.termination_reason == "time_limit"
    assert worst["input"] == 0.0 and worst["start"] <= 1e-9
    # the solve times sit near the budget, not at a free solve's
    assert np.median(rec.extras["solve_cpu_s"]) < 4 * 0.05 * rec.dt_s


# ------------------------------------------------------- failures, modes
def test_a_forced_solver_failure_is_survived_and_counted(monkeypatch):
    # The solver is fed a NaN initial state at these steps, so it fails for real.  Step 0 and
    # the first plan (solved in reset, while _t is 0): no plan at all, so the safe default flies.
    forced = {0, 5, 6, 7, 60}
    # No deadline: under load a deadline would cut other solves short too, and this test counts failures.
    pol = MPCPolicy(MPCConfig(solve_time_fraction=None))
    pack = ShootingNLP.pack_params

    def poisoned(self, x0, *args, **kw):
        return pack(self, np.full_like(x0, np.nan) if pol._t in forced else x0, *args, **kw)

    monkeypatch.setattr(ShootingNLP, "pack_params", poisoned)
    env = make_env(_shortened("1", 8.0), 2, sim="sim2")
    rec = rollout(env, pol, seed=0)
    assert pol.reset_status == ["failed"]
    assert rec.termination_reason == "time_limit" and rec.n_steps == 100
    fails = rec.extras["solver_failures"]
    assert set(np.flatnonzero(fails)) == forced
    assert all(pol.statuses[k] == "failed" for k in forced)
    lim = env.config.limits
    assert np.all(rec.actions[:, :, 0] >= 0) and np.all(rec.actions[:, :, 0] <= lim.v_max_mps)
    assert np.all(np.abs(rec.actions[:, :, 1]) <= lim.w_max_radps)
    # after the failures it solves again, and the team still closes in on its slots
    assert fails[61:].sum() == 0
    assert metrics(rec)["min_distance_mean"] < 14.0


def test_distributed_mode_avoids_collisions_through_the_gap():
    rec, worst = _episode("3", 2, check=True, mode="distributed", **FIGURES)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit"
    assert m["danger_time_s"] == 0.0
    assert abs(m["min_distance_mean"] - 12.0) <= 1.0
    assert worst["input"] == 0.0 and worst["danger"] <= 0.0
    # each AUV's NLP holds one AUV: N solves per step, one solver built
    pol = _policy(2, mode="distributed", **FIGURES)
    assert pol._nlp.n_veh == 1 and pol._nlp.n_others == 1


def test_sqpmethod_is_selectable():
    # Iteration limits only, as the other solver-selection tests: a deadline cut on a loaded machine is a failure.
    rec, worst = _episode("1", 2, check=True, duration_s=8.0, solver="sqpmethod", solve_time_fraction=None)
    assert rec.termination_reason == "time_limit"
    assert rec.extras["solver_failures"].sum() == 0
    assert worst["input"] == 0.0


def test_without_a_deadline_the_expert_is_reproducible():
    # solve_time_fraction=None: iteration limits only, so two runs fly the same actions whatever
    # the machine's load (with the deadline they may differ where it bites).
    runs = [rollout(make_env(_shortened("3", 6.0), 2, sim="sim2"), MPCPolicy(MPCConfig(solve_time_fraction=None)),
                    seed=0) for _ in range(2)]
    assert np.array_equal(runs[0].actions, runs[1].actions)
    assert runs[0].extras["solver_stopped"].sum() == 0


def test_the_gauss_newton_hessian_is_selectable_for_ipopt():
    # Iteration limits only: a solve cut short by the real-time deadline on a loaded machine counts as
    # a failure, and this test is about the option, not the machine (the real-time tests are above).
    rec, worst = _episode("1", 2, check=True, duration_s=4.0, hessian="gauss-newton", solve_time_fraction=None)
    assert rec.termination_reason == "time_limit"
    assert rec.extras["solver_failures"].sum() == 0
    assert worst["input"] == 0.0 and worst["dynamics"] <= MPCConfig().accept_violation


def test_fatrop_is_selectable_or_refused_by_name():
    if not ca.has_nlpsol("fatrop"):
        with pytest.raises(ValueError, match="solver"):
            MPCConfig(solver="fatrop")
        return
    rec, worst = _episode("1", 2, check=True, duration_s=4.0, solver="fatrop", solve_time_fraction=None)
    assert rec.termination_reason == "time_limit"
    assert rec.extras["solver_failures"].sum() == 0
    assert worst["input"] == 0.0


def test_missing_fatrop_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(ca, "has_nlpsol", lambda name: name != "fatrop")
    with pytest.raises(ValueError, match=r"solver='fatrop'.*(sqpmethod|ipopt)"):
        MPCConfig(solver="fatrop")


def test_the_action_box_is_the_envs():
    # A slower, less agile vehicle than Table I's: the NLP is rebuilt with the env's box, and
    # every planned input and action keeps to it; the config has no box of its own.
    v_max, w_max = 1.6, 0.5
    pol = MPCPolicy(MPCConfig())
    checker = PlanChecker(pol)
    env = make_env(_shortened("1", 8.0), 2, sim="sim2", v_max_mps=v_max, w_max_radps=w_max)
    rec = rollout(env, checker, seed=0)
    assert (pol._nlp.v_max_mps, pol._nlp.w_max_radps) == (v_max, w_max)
    assert checker.worst["input"] == 0.0
    assert rec.actions[:, :, 0].max() > 0.9 * v_max  # the team sprints to its slots: the box binds
    assert np.all(rec.extras["action_clip_count"] == 0)
    with pytest.raises(TypeError):
        MPCConfig(v_max_mps=2.0)


@pytest.mark.parametrize("field, value", [("mode", "central"), ("solver", "snopt"), ("horizon", 1),
                                          ("dt_s", 0.0), ("max_obstacles", 0), ("solve_time_fraction", 0.0),
                                          ("solve_time_fraction", 1.5), ("cold_start_solves", 0),
                                          ("acceptable_tol_du", 1e-3), ("hessian", "bfgs")])
def test_bad_config_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        MPCConfig(**{field: value})


def test_the_nlp_is_built_once_and_only_parameters_change():
    pol = _policy(2)
    env = make_env("4", 2, sim="sim2")
    env.reset(seed=0)
    pol.reset(env)
    nlp = pol._nlp
    obs, _ = env.reset(seed=1)
    pol.reset(env)
    assert pol._nlp is nlp
    a = pol.act(None, env.world())
    assert a.shape == (2, 2) and pol.last_ok
