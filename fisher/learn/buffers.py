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


# --------------------------------------------------------------------------------------------------
# On-policy rollouts (PPO, GAIL+PPO): generalised advantage estimation and the rollout of one iteration.


def compute_gae(rewards, values, next_values, terminated, truncated_or_end, gamma: float, lam: float):
    """Generalised advantage estimation (Schulman et al. 2016) -> (advantages, returns), both shaped like rewards.

    rewards, values, next_values: (T, ...) with the time axis first and any batch
    axes after it, e.g. (T, E, N).  ``values[t]`` = V(s_t); ``next_values[t]`` =
    V(s'_t), the value of the observation step t *led to* (at an autoreset, the
    env's ``info["final_obs"]``, not the next episode's first observation).
    terminated, truncated_or_end: bool (T, ...) of the leading axes of rewards
    (e.g. (T, E); trailing axes are broadcast).  A termination has no future:
    its TD target is r_t alone.  A truncation (time limit) is not the end of the
    task: its target r_t + gamma V(s'_t) bootstraps, but the advantage sum stops
    there because s_{t+1} belongs to another episode.  The rollout's last row
    bootstraps from next_values in the same way whether it is marked or not.

        delta_t = r_t + gamma (1 - terminated_t) next_values_t - values_t
        A_t = delta_t + gamma lam (1 - terminated_t) (1 - truncated_or_end_t) A_{t+1},  A_T = 0
        returns_t = A_t + values_t   (the value function's regression target)

    Works on numpy arrays or torch tensors and returns the same kind.
    """
    as_numpy = isinstance(rewards, np.ndarray)
    r = torch.as_tensor(rewards, dtype=torch.float32)
    v = torch.as_tensor(values, dtype=torch.float32)
    nv = torch.as_tensor(next_values, dtype=torch.float32)
    term = torch.as_tensor(terminated, dtype=torch.bool)
    trunc = torch.as_tensor(truncated_or_end, dtype=torch.bool)
    if not (r.shape == v.shape == nv.shape) or term.shape != trunc.shape or r.shape[:term.ndim] != term.shape:
        raise ValueError(f"compute_gae: rewards {tuple(r.shape)}, values {tuple(v.shape)}, next_values "
                         f"{tuple(nv.shape)} must match, and the flags {tuple(term.shape)} / {tuple(trunc.shape)} "
                         f"must be their leading axes")
    cut = trunc | term
    trailing = (1,) * (r.ndim - term.ndim)
    alive = (~term).float().reshape(term.shape + trailing)  # broadcast the flags over e.g. the agent axis
    carry = (~cut).float().reshape(cut.shape + trailing)
    delta = r + gamma * alive * nv - v
    adv = torch.zeros_like(r)
    running = torch.zeros_like(r[0])
    for t in range(r.shape[0] - 1, -1, -1):  # T is a few hundred: a Python loop over time, vectorised over the batch
        running = delta[t] + gamma * lam * carry[t] * running
        adv[t] = running
    ret = adv + v
    return (adv.numpy(), ret.numpy()) if as_numpy else (adv, ret)


class RolloutBuffer:
    """One on-policy iteration: T batch steps of E parallel episodes of N agents (preallocated, float32 tensors).

    Per step (``add``): obs, next_obs (T, E, N, D) (next_obs: the env's
    ``info["final_obs"]``), actions (T, E, N, A) in the env's units, pre_tanh
    (T, E, N, A) (the Gaussian sample u with actions = box(tanh u), on which
    the log-probability is exact), logp (T, E, N) (log-density of u under the
    behaviour policy), values (T, E, N) (V(obs)), rewards (T, E, N) (the env's;
    GAIL+PPO overwrites them with the discriminator's), terminated, truncated
    (T, E) bool.  After :meth:`compute_gae`: next_values, advantages, returns
    (T, E, N).  :meth:`minibatches` serves the rows agent-first, (N, B, ...),
    the layout of the batched networks; all agents of one (t, e) are in the
    same minibatch, so a centralised discriminator could score them together.
    """

    def __init__(self, n_steps: int, n_envs: int, n_agents: int, obs_dim: int, act_dim: int = ACT_DIM):
        if min(n_steps, n_envs, n_agents, obs_dim, act_dim) < 1:
            raise ValueError(f"RolloutBuffer needs positive sizes, got T={n_steps}, E={n_envs}, N={n_agents}, "
                             f"D={obs_dim}, A={act_dim}")
        self.n_steps, self.n_envs, self.n_agents = n_steps, n_envs, n_agents
        self.obs_dim, self.act_dim = obs_dim, act_dim
        t, e, n = n_steps, n_envs, n_agents
        self.obs = torch.zeros(t, e, n, obs_dim)
        self.next_obs = torch.zeros(t, e, n, obs_dim)
        self.actions = torch.zeros(t, e, n, act_dim)
        self.pre_tanh = torch.zeros(t, e, n, act_dim)
        self.logp = torch.zeros(t, e, n)
        self.values = torch.zeros(t, e, n)
        self.rewards = torch.zeros(t, e, n)
        self.next_values = torch.zeros(t, e, n)
        self.advantages = torch.zeros(t, e, n)
        self.returns = torch.zeros(t, e, n)
        self.terminated = torch.zeros(t, e, dtype=torch.bool)
        self.truncated = torch.zeros(t, e, dtype=torch.bool)
        self.step = 0

    @property
    def full(self) -> bool:
        return self.step == self.n_steps

    def reset(self) -> None:
        """Empty the buffer for the next iteration (the arrays are reused)."""
        self.step = 0

    def add(self, obs, actions, pre_tanh, logp, value, reward, terminated, truncated, next_obs) -> None:
        """One batch step: obs, next_obs (E, N, D); actions, pre_tanh (E, N, A); logp, value, reward (E, N);
        terminated, truncated (E,) bool.  numpy arrays or tensors."""
        if self.full:
            raise RuntimeError(f"RolloutBuffer is full ({self.n_steps} steps); update, then reset()")
        t = self.step
        for name, x in (("obs", obs), ("next_obs", next_obs), ("actions", actions), ("pre_tanh", pre_tanh),
                        ("logp", logp), ("values", value), ("rewards", reward)):
            getattr(self, name)[t] = torch.as_tensor(np.asarray(x, np.float32))
        self.terminated[t] = torch.as_tensor(np.asarray(terminated, bool))
        self.truncated[t] = torch.as_tensor(np.asarray(truncated, bool))
        self.step += 1

    def compute_gae(self, next_values: torch.Tensor, gamma: float, lam: float) -> None:
        """Fill next_values, advantages and returns of the stored steps from next_values (T, E, N) = V(next_obs)."""
        t = self.step
        self.next_values[:t] = next_values
        adv, ret = compute_gae(self.rewards[:t], self.values[:t], self.next_values[:t], self.terminated[:t],
                               self.truncated[:t], gamma, lam)
        self.advantages[:t], self.returns[:t] = adv, ret

    def agent_first(self, name: str) -> torch.Tensor:
        """A stored field as (N, T E, ...): agent axis first, the (t, e) rows flattened t-major."""
        x = getattr(self, name)[:self.step]
        x = x.reshape((self.step * self.n_envs,) + x.shape[2:])  # (M, N, ...), M = T E
        return x.transpose(0, 1)

    def minibatches(self, batch_size: int, generator: torch.Generator | None = None, obs_fn=None):
        """One epoch: shuffled minibatches covering every stored (t, e) row exactly once.

        Yields dicts of agent-first tensors: obs (N, B, D'), actions, pre_tanh (N, B, A), logp, values,
        advantages, returns (N, B); B = batch_size except a smaller last minibatch where T E is not a
        multiple of it.  ``obs_fn`` (optional) maps stored observations (..., D) to the networks'
        input (..., D') (e.g. the observation scaler), once for the whole rollout.
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if self.step == 0:
            raise RuntimeError("minibatches() of an empty rollout")
        data = {k: self.agent_first(k) for k in ("obs", "actions", "pre_tanh", "logp", "values", "advantages",
                                                 "returns")}
        if obs_fn is not None:
            data["obs"] = obs_fn(data["obs"])
        m = self.step * self.n_envs
        perm = torch.randperm(m, generator=generator)
        for start in range(0, m, batch_size):
            idx = perm[start:start + batch_size]
            yield {k: v[:, idx] for k, v in data.items()}


# --------------------------------------------------------------------------------------------------
# Context windows of offline trajectories (stage 2: MAIGDT and the Decision Transformer).


def hindsight_window(observations: np.ndarray, t: int, context: int) -> tuple[np.ndarray, np.ndarray]:
    """The next ``context`` (K) states s_t .. s_{t+K-1} of one agent, forward in time, zero-padded.

    observations (T+1, D): one agent's states s_0 .. s_T of an episode (or a
    demonstration); 0 <= t <= T.  Returns states (K, D) float32 with row k =
    s_{t+k} for t + k <= T and zeros after, and mask (K,) bool, True on the
    rows that exist.  Training windows and the one-shot demonstration at
    execution both go through this function, so their alignment is one.
    """
    observations = np.asarray(observations, np.float32)
    T = len(observations) - 1
    if not 0 <= t <= T:
        raise ValueError(f"hindsight_window: t = {t} outside the episode's states 0 .. {T}")
    n = min(context, T - t + 1)
    states = np.zeros((context, observations.shape[-1]), np.float32)
    states[:n] = observations[t:t + n]
    mask = np.zeros(context, bool)
    mask[:n] = True
    return states, mask


def demonstration_step(t: int, n_states: int) -> int:
    """The step of a demonstration of ``n_states`` states (s_0 .. s_T, T = n_states - 1) whose
    window conditions control step ``t``: t itself, held at T - 1 past the demonstration's end
    (the last window with a next state).  The policy at execution and the training windows of
    episodes recorded under a demonstration both go through this function."""
    if n_states < 2:
        raise ValueError(f"a demonstration needs at least 2 states, got {n_states}")
    return min(int(t), n_states - 2)


class TrajectoryWindows:
    """Windows of K steps of one AUV's trajectory, sampled from a :class:`~fisher.data.dataset.Dataset`.

    A window is indexed by (episode e, agent i, step t), t in 0 .. T_e - 1 the
    window's *current* step: the one whose action a_t is predicted.  Its
    context is the last L = min(t + 1, K) steps, t0 = t - L + 1 .. t, stored
    left-aligned and right-padded to K (position j holds step t0 + j).  Right
    padding is what a causal transformer can ignore: a valid token never
    attends to a later one, so only the loss needs the mask.  At execution the
    context of step t is the same L steps, so the window that ends at t is
    exactly what a policy sees at t (DT additionally trains every earlier
    position of the window, on its shorter history).

    Arrays of one window (:meth:`window`; :meth:`sample` stacks B of them as
    torch tensors with a leading batch axis):

    ``states`` (K, D) float32     raw observations s_{t0+j} (not scaled), 0 on padding
    ``actions`` (K, 2) float32    a_{t0+j} in the env's units [v_mps, w_radps], 0 on padding
    ``returns_to_go`` (K,)        sum_{t' >= t0+j} r_{t'} of this agent (undiscounted, the
                                  ``setting``'s reward), 0 on padding
    ``timesteps`` (K,) int64      t0 + j, 0 on padding
    ``mask`` (K,) bool            True on the L valid positions
    ``length`` () int64           L; position L - 1 holds the current step t
    ``history_actions`` (K, 2)    the actions that moved the states of ``states``: the applied ones
                                  (``extras["applied_action"]``) where the episode's actions are
                                  labels (DART, DAgger), else ``actions``; the policy's action tokens
    ``hindsight`` (K, D) float32  the next K states s_t .. s_{t+K-1} (row k = s_{t+k}, forward in
                                  time; s_T, the episode's last state, may be included), 0 past s_T
    ``hindsight_mask`` (K,) bool  True on the rows that exist (min(K, T - t + 1) of them, >= 2)
    ``agent`` () int64            the AUV index i
    ``episode``, ``t`` () int64   where the window came from

    An episode recorded while a policy was conditioned on a demonstration (a DAgger
    iteration) may carry that demonstration's states as ``extras["hindsight_observations"]``
    (T_c + 1, N, D).  Its hindsight windows are then the demonstration's at
    :func:`demonstration_step` (t, T_c + 1), exactly what the driving policy's encoder read at
    step t, rather than the episode's own future: the labels say what to do given that input.

    Sampling is uniform over every (episode, agent, step) of the dataset, from
    a numpy Generator seeded by ``seed``.  ``dataset`` may also be a list of
    datasets (the files of one offline run, all with the same N and D): their
    episodes are pooled, numbered in order (``episode`` counts across the files).

    ``correction_weight`` w (not in the paper; 1: uniform): a window whose current action
    label differs from the action applied at that step (a DAgger label the safety filter
    changed, :mod:`fisher.experts.dagger`) is drawn w times as often as any other.  In a
    DAgger run the corrections are a few per cent of the pooled windows, and they are the
    states where the learner's own action was unsafe.  ``corrected`` (one (T_e, N) bool array
    per episode) and ``corrected_fraction`` say which windows and how many are corrections.
    """

    def __init__(self, dataset: Dataset | list[Dataset], context: int, setting: str = "cooperative", seed: int = 0,
                 correction_weight: float = 1.0):
        from fisher.sim.names import REWARD_SETTINGS
        if context < 1:
            raise ValueError(f"context must be >= 1, got {context}")
        check_correction_weight(correction_weight)
        if setting not in REWARD_SETTINGS:
            raise ValueError(f"setting must be one of {REWARD_SETTINGS}, got {setting!r}")
        datasets = list(dataset) if isinstance(dataset, (list, tuple)) else [dataset]
        if not any(ds.episodes for ds in datasets):
            raise ValueError("TrajectoryWindows needs a dataset with at least one episode")
        k = REWARD_SETTINGS.index(setting)
        self.context, self.setting = int(context), setting
        self.n_agents, self.obs_dim = int(datasets[0].metadata["n_agents"]), int(datasets[0].metadata["obs_dim"])
        for ds in datasets[1:]:
            if (int(ds.metadata["n_agents"]), int(ds.metadata["obs_dim"])) != (self.n_agents, self.obs_dim):
                raise ValueError(f"datasets of {ds.metadata['n_agents']} AUVs / observation size "
                                 f"{ds.metadata['obs_dim']} and of {self.n_agents} / {self.obs_dim} cannot be pooled")
        self.observations, self.actions, self.returns_to_go = [], [], []
        self.history_actions, self.hindsight_sources = [], []
        for rec in (r for ds in datasets for r in ds.episodes):
            obs = np.asarray(rec.extras["observations"], np.float32)  # (T + 1, N, D)
            if obs.shape[1:] != (self.n_agents, self.obs_dim):
                raise ValueError(f"episode observations of shape {obs.shape[1:]}, the dataset's metadata says "
                                 f"({self.n_agents}, {self.obs_dim})")
            r = np.asarray(rec.extras["rewards_all_settings"][:, k], np.float64)  # (T, N)
            self.observations.append(obs)
            self.actions.append(np.asarray(rec.actions, np.float32))
            applied = np.asarray(rec.extras.get("applied_action", rec.actions), np.float32)
            if applied.shape != rec.actions.shape:
                raise ValueError(f"episode extras['applied_action'] of shape {applied.shape}, its actions "
                                 f"{rec.actions.shape}")
            self.history_actions.append(applied)
            src = rec.extras.get("hindsight_observations")
            if src is not None:
                src = np.asarray(src, np.float32)
                if src.ndim != 3 or len(src) < 2 or src.shape[1:] != (self.n_agents, self.obs_dim) \
                        or not np.all(np.isfinite(src)):
                    raise ValueError(f"episode extras['hindsight_observations'] must be finite (T_c + 1 >= 2, "
                                     f"{self.n_agents}, {self.obs_dim}), got {src.shape}")
            self.hindsight_sources.append(src)
            self.returns_to_go.append(np.cumsum(r[::-1], axis=0)[::-1].astype(np.float32))
        self.steps = np.array([len(a) for a in self.actions], np.int64)
        # Every (episode, step) once; the agent is drawn separately.
        self._index = np.concatenate([np.stack([np.full(T, e), np.arange(T)], 1) for e, T in enumerate(self.steps)])
        self.corrected = [np.any(a != h, axis=-1) for a, h in zip(self.actions, self.history_actions)]
        flat = np.concatenate([c.ravel() for c in self.corrected])  # (e, t, i) in C order, as _index x agent
        self.corrected_fraction = float(flat.mean())
        self.correction_weight = float(correction_weight)
        # Cumulative draw weights over (e, t, i), only where they are not uniform, so that w = 1
        # draws exactly the windows it drew before the option existed.
        self._cum_weight = np.cumsum(np.where(flat, self.correction_weight, 1.0)) \
            if self.correction_weight != 1.0 and flat.any() else None
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        """Number of distinct windows: steps x agents."""
        return int(len(self._index) * self.n_agents)

    def window(self, episode: int, agent: int, t: int) -> dict[str, np.ndarray]:
        """The window of AUV ``agent`` whose current step is ``t`` in ``episode`` (arrays as in the class doc)."""
        K = self.context
        T = int(self.steps[episode])
        if not 0 <= t < T or not 0 <= agent < self.n_agents:
            raise ValueError(f"window: step {t} / agent {agent} outside 0 .. {T - 1} / 0 .. {self.n_agents - 1}")
        L = min(t + 1, K)
        t0 = t - L + 1
        obs = self.observations[episode][:, agent]
        out = {"states": np.zeros((K, self.obs_dim), np.float32), "actions": np.zeros((K, 2), np.float32),
               "history_actions": np.zeros((K, 2), np.float32), "returns_to_go": np.zeros(K, np.float32),
               "timesteps": np.zeros(K, np.int64), "mask": np.zeros(K, bool)}
        out["states"][:L] = obs[t0:t + 1]
        out["actions"][:L] = self.actions[episode][t0:t + 1, agent]
        out["history_actions"][:L] = self.history_actions[episode][t0:t + 1, agent]
        out["returns_to_go"][:L] = self.returns_to_go[episode][t0:t + 1, agent]
        out["timesteps"][:L] = np.arange(t0, t + 1)
        out["mask"][:L] = True
        src = self.hindsight_sources[episode]
        if src is None:  # the episode's own future
            out["hindsight"], out["hindsight_mask"] = hindsight_window(obs, t, K)
        else:  # the demonstration the episode's driver read at step t
            out["hindsight"], out["hindsight_mask"] = hindsight_window(src[:, agent], demonstration_step(t, len(src)),
                                                                       K)
        out["length"], out["agent"] = np.int64(L), np.int64(agent)
        out["episode"], out["t"] = np.int64(episode), np.int64(t)
        return out

    def sample(self, batch_size: int, device: str = "cpu") -> dict[str, torch.Tensor]:
        """B windows drawn (with replacement) over (episode, agent, step), uniformly but for the
        corrections' ``correction_weight``: the arrays of
        :meth:`window` stacked, e.g. states (B, K, D), mask (B, K), length (B,), as tensors on ``device``."""
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if self._cum_weight is None:
            rows = self._index[self.rng.integers(0, len(self._index), batch_size)]
            agents = self.rng.integers(0, self.n_agents, batch_size)
        else:
            u = self.rng.random(batch_size) * self._cum_weight[-1]
            flat = np.minimum(np.searchsorted(self._cum_weight, u, side="right"), len(self._cum_weight) - 1)
            rows, agents = self._index[flat // self.n_agents], flat % self.n_agents
        wins = [self.window(int(e), int(i), int(t)) for (e, t), i in zip(rows, agents)]
        return {k: torch.from_numpy(np.stack([w[k] for w in wins])).to(device) for k in wins[0]}


def check_correction_weight(correction_weight) -> float:
    """The correction weight as a float, or a ValueError naming the parameter and its range."""
    if isinstance(correction_weight, bool) or not isinstance(correction_weight, (int, float)) or \
            not 1.0 <= correction_weight < 1000.0:
        raise ValueError(f"correction_weight must be a number in [1, 1000) (1: uniform sampling), got "
                         f"{correction_weight!r}")
    return float(correction_weight)


def dataset_scaler(dataset: Dataset | list[Dataset]) -> ObservationScaler:
    """The :class:`ObservationScaler` of a dataset's observations (or a list of datasets'), pooled over
    files, episodes, steps and AUVs (what MAIGDT and DT are built with:
    ``MAIGDT(n, d, low, high, dataset_scaler(ds), config)``)."""
    datasets = list(dataset) if isinstance(dataset, (list, tuple)) else [dataset]
    return ObservationScaler.fit(np.concatenate([np.asarray(r.extras["observations"], np.float32)
                                                 for ds in datasets for r in ds.episodes]))
