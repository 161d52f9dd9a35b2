"""Learner speed (pytest-benchmark).  Run: pytest benchmarks/test_bench_learn.py --benchmark-only

Goals (issue 8): one SAC update of N = 4 agents batched at least 2.5x faster
than four separate single-agent learners; the discriminator update with
gradient penalty; MADAC updates per second and environment steps per second
while training, for N = 2, 3, 4.  Threads: torch.set_num_threads(THREADS).

"Separate learners" is measured two ways: four ``SAC(1, ...)`` (this package's
learner at N = 1, whose twin critics are already one batched module) and four
textbook single-agent SACs in CleanRL's layout (``textbook_sac.py``).  The
speed-up goal is not met on this CPU: the update is matrix-product bound (about
85 % of a batched update is ``bmm``/``baddbmm`` at about 40 GFLOP/s on one
core), and batching removes only the per-call overhead, so the ratio cannot
exceed about 1.8x on one thread; the test that asserts it is marked xfail.
"""
import time

import numpy as np
import pytest
import torch

from fisher.learn.buffers import ObservationScaler
from fisher.learn.cql import CQL
from fisher.learn.discriminator import Discriminator, DiscriminatorConfig
from fisher.learn.madac import MADAC
from fisher.learn.sac import SAC
from fisher.sim.batch import BatchEnv
from fisher.sim.config import config_with_overrides
from textbook_sac import TextbookSAC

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


def test_sac_update_n4_as_four_textbook_learners(benchmark, rate):
    sacs = [TextbookSAC(17, LOW, HIGH) for _ in range(4)]
    batches = [_batch(1, 17, seed=i) for i in range(4)]
    batches = [(b["obs"][0], b["actions"][0], b["env_reward"][0], b["next_obs"][0]) for b in batches]

    def four():
        for s, b in zip(sacs, batches):
            s.update(*b)
    benchmark.pedantic(four, rounds=100, warmup_rounds=5)
    rate("updates_per_s", 1.0)


def _median_s(fn, rounds: int) -> float:
    for _ in range(5):
        fn()
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


@pytest.mark.xfail(reason="matrix-product bound on CPU: measured 1.4-1.6x on one thread, 1.7-2.0x on two",
                   strict=False)
def test_batched_speedup_goal_n4(benchmark):
    """The goal itself: four separate learners (either kind) take >= 2.5x the batched update's time.
    Interleaved medians, so both see the same machine load."""
    sac = SAC(4, 17, LOW, HIGH)
    batch = _batch(4, 17)
    ours = [SAC(1, 17, LOW, HIGH) for _ in range(4)]
    ours_b = [_batch(1, 17, seed=i) for i in range(4)]
    textbook = [TextbookSAC(17, LOW, HIGH) for _ in range(4)]
    textbook_b = [(b["obs"][0], b["actions"][0], b["env_reward"][0], b["next_obs"][0]) for b in ours_b]
    timing = {}

    def measure():
        timing["batched"] = _median_s(lambda: sac.update(batch, batch["env_reward"]), 50)
        timing["sac1"] = _median_s(lambda: [s.update(b, b["env_reward"]) for s, b in zip(ours, ours_b)], 25)
        timing["textbook"] = _median_s(lambda: [s.update(*b) for s, b in zip(textbook, textbook_b)], 25)
    benchmark.pedantic(measure, rounds=1, iterations=1)
    ratios = {k: timing[k] / timing["batched"] for k in ("sac1", "textbook")}
    benchmark.extra_info.update({f"speedup_vs_{k}": v for k, v in ratios.items()})
    assert min(ratios.values()) >= 2.5, f"batched speed-up {ratios} below the 2.5x goal"


@pytest.mark.parametrize("n", [2, 4])
def test_cql_update(benchmark, n, rate):
    # CQL's update: SAC's plus the conservative term, whose critic passes score 3 x 10 sampled
    # actions per state (uniform, policy at s, policy at s'): it sets fig8's CQL run time.
    cql = CQL(n, 4 * n + 4, LOW, HIGH)
    batch = _batch(n, 4 * n + 4)
    benchmark.pedantic(lambda: cql.update(batch, batch["env_reward"]), rounds=30, warmup_rounds=3)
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
