"""Simulator speed (pytest-benchmark).  Run: pytest benchmarks --benchmark-only

Goals (issue 2): one sim2 step with N = 4 through the PettingZoo API under
100 us; the batched sim2 step at B = 4096, N = 4 at least 3 million
agent-steps per second.  Each benchmark stores agent-steps/s in extra_info.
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


def test_pettingzoo_step_sim2_n4(benchmark):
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
    benchmark.extra_info["agent_steps_per_s"] = N / benchmark.stats.stats.mean


@pytest.mark.parametrize("batch_size", [1, 64, 1024, 4096])
def test_batch_step_sim2_n4(benchmark, batch_size):
    env = BatchEnv("4", N, batch_size, EnvConfig())
    env.reset(seed=0)
    act = _steady_action((batch_size, N, 2))
    state = {"steps": 0}

    def setup():
        if state["steps"] >= 200:
            env.reset(seed=0)
            state["steps"] = 0
        state["steps"] += 1
        return (), {}

    rounds = max(20, min(2000, 200000 // batch_size))
    benchmark.pedantic(lambda: env.step(act), setup=setup, rounds=rounds, warmup_rounds=3)
    assert np.all(env.status == 0)  # every episode was still running: full work measured
    benchmark.extra_info["agent_steps_per_s"] = batch_size * N / benchmark.stats.stats.mean


AGENTS = [4, 16384]


def _states(n):
    rng = np.random.default_rng(0)
    x = np.zeros((n, 6))
    x[:, :3] = rng.uniform(-1, 1, (n, 3))
    x[:, 3] = 1.2
    return x, np.tile([1.5, 0.1], (n, 1)), np.tile([0.1, 0.05], (n, 1))


@pytest.mark.parametrize("n_auvs", AGENTS)
def test_dynamics_numpy(benchmark, n_auvs):
    x, a, c = _states(n_auvs)
    benchmark(step_auvs, x, a, c)
    benchmark.extra_info["agent_steps_per_s"] = n_auvs / benchmark.stats.stats.mean


@pytest.mark.parametrize("n_auvs", AGENTS)
def test_dynamics_torch(benchmark, n_auvs):
    torch.set_num_threads(2)
    x, a, c = (torch.tensor(v) for v in _states(n_auvs))
    with torch.no_grad():
        benchmark(step_auvs, x, a, c, backend="torch")
    benchmark.extra_info["agent_steps_per_s"] = n_auvs / benchmark.stats.stats.mean


@pytest.mark.parametrize("n_auvs", AGENTS)
def test_dynamics_casadi_map(benchmark, n_auvs):
    x, a, c = _states(n_auvs)
    F = casadi_step_function().map(n_auvs)
    xt, at, ct = x.T.copy(), a.T.copy(), c.T.copy()
    benchmark(F, xt, at, ct)
    benchmark.extra_info["agent_steps_per_s"] = n_auvs / benchmark.stats.stats.mean
