"""Learner speed (pytest-benchmark).  Run: pytest benchmarks/test_bench_learn.py --benchmark-only

Goals (issue 8): one SAC update of N = 4 agents batched at least 2.5x faster
than four separate single-agent learners; the discriminator update with
gradient penalty; MADAC updates per second and environment steps per second
while training, for N = 2, 3, 4.  Threads: torch.set_num_threads(THREADS).
"""
import numpy as np
import pytest
import torch

from fisher.learn.buffers import ObservationScaler
from fisher.learn.discriminator import Discriminator, DiscriminatorConfig
from fisher.learn.madac import MADAC
from fisher.learn.sac import SAC
from fisher.sim.batch import BatchEnv
from fisher.sim.config import config_with_overrides

THREADS = 1
LOW, HIGH = [0.0, -1.0], [2.4, 1.0]
B = 256


def _batch(n, d, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randn(n, B, d, generator=g), "next_obs": torch.randn(n, B, d, generator=g),
            "actions": torch.rand(n, B, 2, generator=g) * torch.tensor([2.4, 2.0]) - torch.tensor([0.0, 1.0]),
            "env_reward": torch.randn(n, B, generator=g)}


@pytest.fixture(autouse=True)
def _threads():
    before = torch.get_num_threads()
    torch.set_num_threads(THREADS)
    yield
    torch.set_num_threads(before)


def test_sac_update_n4_batched(benchmark, rate):
    sac = SAC(4, 17, LOW, HIGH)
    batch = _batch(4, 17)
    benchmark.pedantic(lambda: sac.update(batch, batch["env_reward"]), rounds=200, warmup_rounds=10)
    rate("updates_per_s", 1.0)


def test_sac_update_n4_as_four_separate_learners(benchmark, rate):
    sacs = [SAC(1, 17, LOW, HIGH) for _ in range(4)]
    batches = [_batch(1, 17, seed=i) for i in range(4)]

    def four():
        for s, b in zip(sacs, batches):
            s.update(b, b["env_reward"])
    benchmark.pedantic(four, rounds=100, warmup_rounds=5)
    rate("updates_per_s", 1.0)


@pytest.mark.parametrize("centralised", [True, False])
def test_discriminator_update_with_gradient_penalty_n4(benchmark, centralised):
    d = Discriminator(4, 17, 2, DiscriminatorConfig(centralised=centralised))
    p, e = _batch(4, 17, 1), _batch(4, 17, 2)
    benchmark.pedantic(lambda: d.update((p["obs"], p["actions"]), (e["obs"], e["actions"])), rounds=200,
                       warmup_rounds=10)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_madac_update(benchmark, n, rate):
    d = 4 * n + 4
    scaler = ObservationScaler(np.zeros(d), np.ones(d))
    learner = MADAC(n, d, LOW, HIGH, scaler)
    p, e = _batch(n, d + 1, 1), _batch(n, d + 1, 2)
    benchmark.pedantic(lambda: learner.update(p, e), rounds=100, warmup_rounds=5)
    rate("updates_per_s", 1.0)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_training_env_step_with_actor(benchmark, n, rate):
    """One batch step of 4 sim2 episodes with the actors choosing the actions (no update)."""
    env = BatchEnv("1", n, 4, config_with_overrides("sim2", {"randomize": True}), autoreset=True)
    d = env.obs_dim
    learner = MADAC(n, d, LOW, HIGH, ObservationScaler(np.zeros(d), np.ones(d)))
    state = {"obs": env.reset(seed=0)[0]}

    def step():
        state["obs"] = env.step(learner.act(state["obs"]))[0]
    benchmark.pedantic(step, rounds=500, warmup_rounds=10)
    rate("env_steps_per_s", 4)
