"""Simulator speed (pytest-benchmark).  Run: pytest benchmarks --benchmark-only

Goals (issue 2): one sim2 step with N = 4 through the PettingZoo API under
100 us; the batched sim2 step at B = 4096, N = 4 at least 3 million
agent-steps per second.  Each benchmark stores agent-steps/s in extra_info, and
the two goals are asserted on the fastest round: run them on an otherwise idle
machine (the batched kernel uses every core; with two training jobs running,
B = 4096 measured 1.1 M agent-steps/s here, and fails its goal).
"""
import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.dynamics.discretize import casadi_step_function, step_auvs
from fisher.sim.batch import BatchEnv
from fisher.sim.config import EnvConfig

N = 4


def _steady_action(shape):
    a = np.zeros(shape)
    a[..., 0] = 1.2  # the target's speed: the episode lasts long enough
    return a


def test_pettingzoo_step_sim2_n4(benchmark, rate):
    env = make_env("4", N, sim="sim2", seed=0)
    env.reset()
    actions = {a: np.array([1.2, 0.0], dtype=np.float32) for a in env.possible_agents}
    state = {"steps": 0}

    def setup():
        if state["steps"] >= 200 or not env.agents:  # stay well inside one episode
            env.reset()
            state["steps"] = 0
        state["steps"] += 1
        return (), {}

    benchmark.pedantic(lambda: env.step(actions), setup=setup, rounds=3000, warmup_rounds=20)
    if rate("agent_steps_per_s", N) is not None:
        assert benchmark.stats.stats.min < 100e-6  # the goal: one PettingZoo step under 100 us


@pytest.mark.parametrize("batch_size", [1, 64, 1024, 4096])
def test_batch_step_sim2_n4(benchmark, rate, batch_size):
    env = BatchEnv("4", N, batch_size, EnvConfig())
    env.reset(seed=0)
    act = _steady_action((batch_size, N, 2))
    state = {"steps": 0, "ended": False}

    def setup():
        state["ended"] |= bool(np.any(env.status != 0))  # checked before every step, resets included
        if state["steps"] >= 200:
            env.reset(seed=0)
            state["steps"] = 0
        state["steps"] += 1
        return (), {}

    rounds = max(20, min(2000, 200000 // batch_size))
    benchmark.pedantic(lambda: env.step(act), setup=setup, rounds=rounds, warmup_rounds=3)
    assert not state["ended"] and np.all(env.status == 0)  # every episode ran throughout: full work measured
    steps_per_s = rate("agent_steps_per_s", batch_size * N)
    if steps_per_s is not None and batch_size == 4096:
        assert batch_size * N / benchmark.stats.stats.min >= 3e6  # the goal: >= 3 M agent-steps/s


AGENTS = [4, 16384]


def _states(n):
    rng = np.random.default_rng(0)
    x = np.zeros((n, 6))
    x[:, :3] = rng.uniform(-1, 1, (n, 3))
    x[:, 3] = 1.2
    return x, np.tile([1.5, 0.1], (n, 1)), np.tile([0.1, 0.05], (n, 1))


@pytest.mark.parametrize("n_auvs", AGENTS)
def test_dynamics_numpy(benchmark, rate, n_auvs):
    x, a, c = _states(n_auvs)
    benchmark(step_auvs, x, a, c)
    rate("agent_steps_per_s", n_auvs)


@pytest.mark.parametrize("n_auvs", AGENTS)
def test_dynamics_torch(benchmark, rate, n_auvs):
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    x, a, c = (torch.tensor(v) for v in _states(n_auvs))
    try:
        with torch.no_grad():
            benchmark(step_auvs, x, a, c, backend="torch")
    finally:
        torch.set_num_threads(before)
    rate("agent_steps_per_s", n_auvs)


@pytest.mark.parametrize("n_auvs", AGENTS)
def test_dynamics_casadi_map(benchmark, rate, n_auvs):
    x, a, c = _states(n_auvs)
    F = casadi_step_function().map(n_auvs)
    xt, at, ct = x.T.copy(), a.T.copy(), c.T.copy()
    benchmark(F, xt, at, ct)
    rate("agent_steps_per_s", n_auvs)
