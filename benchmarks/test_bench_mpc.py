"""MPC expert per-step solve time (pytest-benchmark).  Run: pytest benchmarks --benchmark-only

Goals (issue 6): every control step's planning inside the 80 ms control period
(the solves' budget is 60 % of it), and a centralised N = 4 mean under 15 ms.
Each case flies one whole episode of scenario 4 in sim2 (seed 0) with the MPC
expert and stores the per-step figures in extra_info (milliseconds):
``mean_ms``, ``p95_ms``, ``max_ms`` of the wall-clock planning time per step
(formation update and solves), ``cpu_mean_ms``/``cpu_max_ms`` of its CPU time
(the difference is time the OS gave to other jobs: on a shared machine compare
these), ``over_period`` steps at or over the control period, ``stopped`` steps
the deadline cut short, ``failures``, and the episode's expert figures.
pytest-benchmark's own timing is that of the whole episode (one round).

The default solver (ipopt) is benchmarked for N = 2, 3, 4; sqpmethod for
N = 4, the comparison that chose the default.  CasADi and its ipopt/MUMPS run
single-threaded here (OMP/OpenBLAS threads pinned to 1 before casadi loads
them), so the figures are those of one core.
"""
import os

# One core per solve: MUMPS/OpenBLAS threads only add synchronisation on problems this small,
# and on a 2-core CI machine they would compete with the simulator.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fisher import make_env  # noqa: E402
from fisher.data.rollout import rollout  # noqa: E402
from fisher.eval.metrics import metrics  # noqa: E402
from fisher.experts.mpc import MPCConfig, MPCPolicy  # noqa: E402

CASES = [(2, "ipopt"), (3, "ipopt"), (4, "ipopt"), (4, "sqpmethod")]


@pytest.mark.parametrize("n, solver", CASES, ids=[f"N{n}-{s}" for n, s in CASES])
def test_mpc_solve_time_scenario4(benchmark, n, solver):
    env = make_env("4", n, sim="sim2")
    policy = MPCPolicy(MPCConfig(solver=solver))
    env.reset(seed=0)
    policy.reset(env)  # build the NLP outside the timed episode
    out = {}

    def episode():
        out["rec"] = rollout(env, policy, seed=0)

    benchmark.pedantic(episode, rounds=1, iterations=1, warmup_rounds=0)
    rec = out["rec"]
    t, cpu = rec.extras["solve_time_s"] * 1e3, rec.extras["solve_cpu_s"] * 1e3
    m = metrics(rec)
    period_ms = rec.dt_s * 1e3
    benchmark.extra_info.update(
        steps=int(rec.n_steps), mean_ms=round(float(t.mean()), 2), p95_ms=round(float(np.percentile(t, 95)), 2),
        max_ms=round(float(t.max()), 1), cpu_mean_ms=round(float(cpu.mean()), 2),
        cpu_max_ms=round(float(cpu.max()), 1), over_period=int(np.sum(t >= period_ms)),
        stopped=int(rec.extras["solver_stopped"].sum()), failures=int(rec.extras["solver_failures"].sum()),
        min_distance_mean_m=round(float(m["min_distance_mean"]), 3),
        consistency_mean=round(float(m["consistency_mean"]), 2),
        min_obstacle_distance_m=round(float(m["min_obstacle_distance"]), 3), danger_time_s=float(m["danger_time_s"]))
    assert rec.termination_reason == "time_limit"  # a full episode was measured
    if solver == MPCConfig().solver:
        # The default's work fits the control period at every step.  (sqpmethod is stopped only
        # between SQP iterations, and one QP can take tens of ms: recorded, not asserted.)
        assert cpu.max() < period_ms
