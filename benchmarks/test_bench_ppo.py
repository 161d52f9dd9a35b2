"""PPO / GAIL+PPO speed (pytest-benchmark).  Run: pytest benchmarks/test_bench_ppo.py --benchmark-only

Issue 9's Speed section: PPO update throughput (rollout samples per second of
update: T x E (s, a) rows of every agent, each seen ``epochs`` times) for N = 2
at the default sizes (a rollout of 512 steps x 4 envs, 10 epochs of minibatches
of 64, 3 x 128 MLPs), the same for a GAIL+PPO iteration (with its discriminator
steps and reward relabelling), and environment steps per second while
collecting a GAIL+PPO rollout.  Threads: torch.set_num_threads(THREADS).
"""
import numpy as np
import pytest
import torch

from fisher.learn.buffers import ObservationScaler, ReplayBuffer, RolloutBuffer
from fisher.learn.gail_ppo import GAILPPO
from fisher.learn.ppo import PPO, PPOConfig
from fisher.sim.batch import BatchEnv
from fisher.sim.config import config_with_overrides

THREADS = 1
LOW, HIGH = [0.0, -1.0], [2.4, 1.0]
N, D, E = 2, 12, 4  # N = 2 AUVs in sim2: observation size 4N + 2 N_o = 12
T = PPOConfig().rollout_steps


@pytest.fixture(autouse=True)
def _threads():
    before = torch.get_num_threads()
    torch.set_num_threads(THREADS)
    yield
    torch.set_num_threads(before)


def _rollout(obs_dim: int, seed: int = 0) -> RolloutBuffer:
    """A full rollout of random data at the default sizes (the update's cost does not depend on the values)."""
    g = torch.Generator().manual_seed(seed)
    buf = RolloutBuffer(T, E, N, obs_dim)
    for _ in range(T):
        obs = torch.randn(E, N, obs_dim, generator=g)
        buf.add(obs, torch.rand(E, N, 2, generator=g) * torch.tensor([2.4, 2.0]) - torch.tensor([0.0, 1.0]),
                torch.randn(E, N, 2, generator=g), torch.randn(E, N, generator=g) - 2.0, torch.randn(E, N, generator=g),
                torch.randn(E, N, generator=g), torch.rand(E, generator=g) < 0.001,
                torch.rand(E, generator=g) < 0.001, obs)
    return buf


def test_ppo_update_n2(benchmark, rate):
    ppo = PPO(N, D + 1, LOW, HIGH)
    roll = _rollout(D + 1)
    benchmark.pedantic(lambda: ppo.update(roll), rounds=3, warmup_rounds=1)
    rate("rollout_samples_per_s", T * E)


def test_gail_ppo_update_n2(benchmark, rate):
    learner = GAILPPO(N, D, LOW, HIGH, ObservationScaler(np.zeros(D), np.ones(D)))
    rng = np.random.default_rng(0)
    expert = ReplayBuffer(5000, N, D, LOW, HIGH)
    expert.add(rng.normal(size=(5000, N, D)), rng.uniform(LOW, HIGH, (5000, N, 2)), rng.normal(size=(5000, N, D)),
               np.zeros((5000, N)), np.zeros(5000, bool))
    roll = _rollout(D)
    benchmark.pedantic(lambda: learner.update(roll, expert), rounds=3, warmup_rounds=1)
    rate("rollout_samples_per_s", T * E)


def test_gail_ppo_collect_env_step_n2(benchmark, rate):
    """One batch step of 4 sim2 episodes while collecting: explore, env step, store in the rollout."""
    env = BatchEnv("1", N, E, config_with_overrides("sim2", {"randomize": True}), autoreset=True)
    learner = GAILPPO(N, env.obs_dim, LOW, HIGH, ObservationScaler(np.zeros(env.obs_dim), np.ones(env.obs_dim)))
    roll = RolloutBuffer(T, E, N, env.obs_dim)
    state = {"obs": env.reset(seed=0)[0]}

    def step():
        if roll.full:
            roll.reset()
        actions, extras = learner.explore(state["obs"])
        obs, rew, term, trunc, info = env.step(actions)
        roll.add(obs=state["obs"], actions=actions, reward=rew, terminated=term, truncated=trunc,
                 next_obs=info["final_obs"], **extras)
        state["obs"] = obs
    benchmark.pedantic(step, rounds=500, warmup_rounds=10)
    rate("env_steps_per_s", E)
