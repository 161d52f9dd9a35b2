"""Replay buffers with DAC's absorbing states, for the N agents of one team.

A transition is stored jointly for all agents (one row: every agent's
observation, action and next observation at one time step), so that the
centralised discriminator can score the team while each agent's SAC reads its
own slice ``[:, i]``: the per-agent buffers R_i of Algorithm 1 are the agent
axis of one preallocated array.

Absorbing states (Kostrikov et al. 2019, "Discriminator-Actor-Critic").  Every
stored state has one extra indicator dimension, 0 for real states.  The
absorbing state s_a is all zeros with the indicator 1.  When an episode
*terminates* (collision, target lost), its last transition goes to s_a instead
of the terminal observation, and the self-loop (s_a, a, s_a) is stored after
it, with a uniformly random action a.  A time-limit truncation stores the real
last transition and nothing more.  With s_a in the buffer no transition needs
a "done" mask: the value of s_a is learned like any other (its reward comes
from the discriminator), and a truncated episode bootstraps from its next state.
"""
from __future__ import annotations

import numpy as np
import torch

from fisher.data.dataset import Dataset

ACT_DIM = 2


def absorbing_state(obs_dim: int) -> np.ndarray:
    """(obs_dim + 1,) the absorbing state: zeros, indicator 1."""
    s = np.zeros(obs_dim + 1, dtype=np.float32)
    s[-1] = 1.0
    return s


def with_indicator(obs: np.ndarray) -> np.ndarray:
    """Observations (..., D) -> (..., D + 1) with the absorbing indicator 0."""
    obs = np.asarray(obs, dtype=np.float32)
    return np.concatenate([obs, np.zeros(obs.shape[:-1] + (1,), np.float32)], axis=-1)


class ReplayBuffer:
    """Joint transitions of N agents in a ring of ``capacity`` rows (preallocated).

    Arrays: obs, next_obs (C, N, D + 1) float32 (D + 1: the absorbing
    indicator), actions (C, N, 2) float32 in the env's units, env_reward (C, N)
    float32 (the environment's reward, 0 for absorbing transitions; MADAC
    ignores it, the reward-based baselines use it).
    """

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, action_low, action_high, seed: int = 0):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity, self.n_agents, self.obs_dim = int(capacity), int(n_agents), int(obs_dim)
        shape = (self.capacity, self.n_agents)
        self.obs = np.zeros(shape + (obs_dim + 1,), np.float32)
        self.next_obs = np.zeros(shape + (obs_dim + 1,), np.float32)
        self.actions = np.zeros(shape + (ACT_DIM,), np.float32)
        self.env_reward = np.zeros(shape, np.float32)
        self.low = np.asarray(action_low, np.float32)
        self.high = np.asarray(action_high, np.float32)
        self.size, self.cursor = 0, 0
        self.rng = np.random.default_rng(seed)

    def _put(self, obs, actions, next_obs, env_reward) -> None:
        """Append K rows: obs/next_obs (K, N, D + 1), actions (K, N, 2), env_reward (K, N)."""
        k = len(obs)
        idx = (self.cursor + np.arange(k)) % self.capacity
        self.obs[idx], self.actions[idx], self.next_obs[idx], self.env_reward[idx] = obs, actions, next_obs, env_reward
        self.cursor = int((self.cursor + k) % self.capacity)
        self.size = int(min(self.size + k, self.capacity))

    def add(self, obs, actions, next_obs, env_reward, terminated) -> int:
        """Add one step of E parallel episodes: obs/next_obs (E, N, D), actions (E, N, 2),
        env_reward (E, N), terminated (E,) bool (a real termination, not a truncation).

        Rows that terminated get next state s_a and the self-loop; returns the rows added.
        """
        terminated = np.asarray(terminated, dtype=bool)
        o, o2 = with_indicator(obs), with_indicator(next_obs)
        o2[terminated] = absorbing_state(self.obs_dim)
        self._put(o, actions, o2, env_reward)
        m = int(terminated.sum())
        if m:
            s_a = np.broadcast_to(absorbing_state(self.obs_dim), (m, self.n_agents, self.obs_dim + 1))
            a = self.rng.uniform(self.low, self.high, (m, self.n_agents, ACT_DIM)).astype(np.float32)
            self._put(s_a, a, s_a, np.zeros((m, self.n_agents), np.float32))
        return len(o) + m

    def add_dataset(self, dataset: Dataset) -> None:
        """Add every episode of a dataset (``fisher demos`` or ``fisher collect``) the same way."""
        for rec in dataset.episodes:
            o = rec.extras["observations"]  # (T + 1, N, D)
            T = rec.n_steps
            if o.shape[1:] != (self.n_agents, self.obs_dim):
                raise ValueError(f"dataset episodes have observations of shape {o.shape[1:]}, the buffer needs "
                                 f"({self.n_agents}, {self.obs_dim}) (N agents, observation size)")
            terminated = np.zeros(T, dtype=bool)
            terminated[-1] = rec.terminated
            # Stored rewards are of the record's setting; the cooperative one is in rewards_all_settings[:, 0].
            self.add(o[:-1], rec.actions, o[1:], rec.extras["rewards_all_settings"][:, 0], terminated)

    def sample(self, batch_size: int, device: str = "cpu") -> dict[str, torch.Tensor]:
        """B random rows, agent axis first: obs, next_obs (N, B, D + 1), actions (N, B, 2), env_reward (N, B)."""
        if self.size == 0:
            raise RuntimeError("sample() from an empty replay buffer")
        idx = self.rng.integers(0, self.size, batch_size)
        out = {"obs": self.obs[idx], "actions": self.actions[idx], "next_obs": self.next_obs[idx],
               "env_reward": self.env_reward[idx]}
        return {k: torch.from_numpy(np.ascontiguousarray(np.swapaxes(v, 0, 1))).to(device) for k, v in out.items()}

    # --- checkpoints: the buffer's content and its sampler's state ---
    def state_arrays(self) -> dict[str, np.ndarray]:
        n = self.size
        return {"obs": self.obs[:n], "next_obs": self.next_obs[:n], "actions": self.actions[:n],
                "env_reward": self.env_reward[:n], "counters": np.array([self.size, self.cursor], np.int64)}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        size, cursor = (int(v) for v in arrays["counters"])
        if not 0 <= size <= self.capacity or not 0 <= cursor < self.capacity:
            raise ValueError(f"replay buffer: size {size} / cursor {cursor} do not fit capacity {self.capacity}")
        for key in ("obs", "next_obs", "actions", "env_reward"):
            target = getattr(self, key)
            if arrays[key].shape != (size,) + target.shape[1:]:
                raise ValueError(f"replay buffer {key!r}: shape {arrays[key].shape}, expected "
                                 f"{(size,) + target.shape[1:]}")
            target[:size] = arrays[key]
        self.size, self.cursor = size, cursor


class ObservationScaler:
    """Fixed per-feature standardisation of observations, (s - mean) / std.

    Fitted once on the expert data (pooled over agents and steps) and kept with
    the policy, so that training and execution scale alike.  A feature that is
    constant in the data (e.g. the obstacle entries in a scenario without
    obstacles) keeps std 1.  Absorbing states stay (0, ..., 0, 1).
    """

    def __init__(self, mean, std):
        self.mean = torch.as_tensor(np.asarray(mean, np.float32))
        self.std = torch.as_tensor(np.asarray(std, np.float32))
        if self.mean.shape != self.std.shape or self.mean.ndim != 1 or not bool((self.std > 0).all()):
            raise ValueError("ObservationScaler: mean and std must be (D,) with std > 0")

    @classmethod
    def fit(cls, observations: np.ndarray) -> "ObservationScaler":
        """From observations (..., D) without indicator."""
        flat = np.asarray(observations, np.float64).reshape(-1, np.shape(observations)[-1])
        std = flat.std(axis=0)
        return cls(flat.mean(axis=0), np.where(std > 1e-6, std, 1.0))

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        """obs (..., D + 1) with the indicator last -> scaled, same shape."""
        real = 1.0 - obs[..., -1:]
        return torch.cat([(obs[..., :-1] - self.mean) / self.std * real, obs[..., -1:]], dim=-1)
