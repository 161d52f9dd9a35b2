"""Conservative Q-learning (Kumar et al. 2020), the SAC-based CQL(H) of d3rlpy's ``CQLImpl(SACImpl)``.

:class:`CQL` is :class:`~fisher.learn.sac.SAC` whose critic loss gets the
conservative penalty; actor and temperature updates are SAC's.  For agent i and
each of its twin critics Q (in plain sight, per state s of the batch):

    gap(s)  = log( 1/M sum_j exp(Q(s, a_j)) / p(a_j) )  -  Q(s, a_data)
    critic loss += w * mean_s gap(s)          (w = conservative_weight = 5)

The first term is an importance-sampled estimate of log int exp Q(s, a) da
(the CQL(H) regulariser, the soft maximum of Q over the whole action box):
M = 3 n samples, n = ``n_action_samples`` (10) of each of

* a ~ Uniform(action box), p = 2^-A in the critic's [-1, 1]^A action units;
* a ~ pi(. | s), p = the policy's density;
* a ~ pi(. | s'), p = its density (d3rlpy, and the CQL paper's code, score
  next-state actions with the critic at s).

Sampled actions carry no gradient (as in d3rlpy); the densities are those of
the critic's normalised actions (the env-unit density times prod(scale)).
Minimising the gap pushes Q down where the soft maximum puts its weight
(actions the data do not back) and up on the data's own actions.  If Q is
constant in the action the gap's gradient is exactly zero (the softmax
weights sum to 1), whatever the samples.  The -log M, which d3rlpy leaves
out, does not change a gradient; with it the gap of a Q constant in the
action is log(mean_j 1/p_j), e.g. log(4) = log(box volume) for uniform
samples in a 2-D box.

Lagrange (off by default, as d3rlpy's ``alpha_learning_rate=0``): with
``lagrange=True`` the weight is w alpha', alpha' = exp(log alpha') per agent
clipped to [0, 1e6], and the penalty w alpha' (gap - lagrange_threshold);
alpha' follows gradient *ascent* on that penalty (it grows while the gap is
above the threshold).

:class:`CQLLearner` is the offline learner of ``fisher train cql``:
decentralised critics, agent i's Q reading its own (observation, action) as
MADAC's (a penalty over the team's joint actions would need 10 samples to
cover a 2N-dimensional box), trained on the dataset's cooperative
environment reward, absorbing self-loops paid
:func:`~fisher.learn.evaluate.failure_reward` as SAC+CTDE does.

Shapes: obs, next_obs (N, B, D + 1) scaled with the absorbing indicator last,
actions (N, B, 2) in the env's units, rewards (N, B).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from fisher.data.dataset import Dataset
from fisher.learn.buffers import ObservationScaler, ReplayBuffer
from fisher.learn.evaluate import failure_reward
from fisher.learn.policy import save_policy
from fisher.learn.sac import SAC, SACConfig, act_team
from fisher.learn.sac_ctde import env_reward_with_absorbing


@dataclass(frozen=True)
class CQLConfig:
    """CQL's defaults (the paper and d3rlpy): conservative weight 5, 10 sampled actions per
    kind, no Lagrange; ``sac``: the underlying SAC (gamma, lr, batch, networks)."""

    sac: SACConfig = field(default_factory=SACConfig)
    conservative_weight: float = 5.0
    n_action_samples: int = 10
    lagrange: bool = False
    lagrange_threshold: float = 10.0  # the target gap of the Lagrange form (d3rlpy's alpha_threshold)
    lagrange_lr: float = 1e-4
    initial_lagrange_alpha: float = 1.0

    def __post_init__(self):
        checks = [("conservative_weight", self.conservative_weight >= 0, ">= 0"),
                  ("n_action_samples", isinstance(self.n_action_samples, int) and self.n_action_samples >= 1,
                   "an integer >= 1"),
                  ("lagrange_lr", self.lagrange_lr > 0, "> 0"),
                  ("initial_lagrange_alpha", self.initial_lagrange_alpha > 0, "> 0")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"CQLConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


def soft_maximum(q_samples: torch.Tensor, log_density: torch.Tensor) -> torch.Tensor:
    """Importance-sampled log int exp Q(s, a) da over the last axis: log(1/M sum_j exp(q_j - log p_j)).

    q_samples (..., M) Q of M sampled actions, log_density (..., M) (broadcastable) the log-density
    each was drawn from, in the critic's action units -> (...).
    """
    return torch.logsumexp(q_samples - log_density, dim=-1) - math.log(q_samples.shape[-1])


class CQL(SAC):
    """Agent-batched SAC with CQL(H)'s conservative critic penalty (decentralised critics)."""

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, config: CQLConfig = CQLConfig()):
        super().__init__(n_agents, obs_dim, action_low, action_high, config.sac)
        self.cql_config = config
        self.act_dim = len(action_low)
        if config.lagrange:
            self.log_lagrange_alpha = nn.Parameter(
                torch.full((n_agents,), math.log(config.initial_lagrange_alpha)))
            self.lagrange_opt = torch.optim.Adam([self.log_lagrange_alpha], lr=config.lagrange_lr)

    def conservative_gap(self, obs: torch.Tensor, next_obs: torch.Tensor, q_data: torch.Tensor) -> torch.Tensor:
        """The gap (2, N): soft maximum of Q over the box minus Q on the data, averaged over the batch.

        obs, next_obs (N, B, D); q_data (2, N, B) = Q(obs, data actions), with its graph.
        """
        n, b, d = obs.shape
        m, a_dim = self.cql_config.n_action_samples, self.act_dim

        def rep(x):  # (N, B, D) -> (N, B M, D): every state M times, for its M sampled actions
            return x[:, :, None].expand(n, b, m, d).reshape(n, b * m, d)
        obs_m, next_m = rep(obs), rep(next_obs)
        actor = self.actor
        log_scale = torch.log(actor.scale).sum()  # env-unit density -> density of the normalised action
        with torch.no_grad():  # the samples are constants of the critic's loss
            a_unif = actor.centre + actor.scale * (2.0 * torch.rand(n, b * m, a_dim) - 1.0)
            a_pi, logp_pi, _ = actor(obs_m)
            a_next, logp_next, _ = actor(next_m)
        logp_unif = torch.full((n, b * m), -a_dim * math.log(2.0))
        actions = torch.cat([a_unif, a_pi, a_next], dim=1)  # (N, 3 B M, A), all scored at s
        log_p = torch.cat([logp_unif, logp_pi + log_scale, logp_next + log_scale], dim=1)
        q = self.critic(self.critic_input(torch.cat([obs_m] * 3, dim=1), actions))  # (2, N, 3 B M)
        q = q.view(2, n, 3, b, m).permute(0, 1, 3, 2, 4).reshape(2, n, b, 3 * m)
        log_p = log_p.view(n, 3, b, m).permute(0, 2, 1, 3).reshape(n, b, 3 * m)
        return (soft_maximum(q, log_p) - q_data).mean(dim=-1)

    def critic_loss(self, batch, reward, alpha):
        """SAC's soft Bellman loss plus the conservative penalty, summed over both critics and the agents."""
        bellman, q, extra = super().critic_loss(batch, reward, alpha)
        cfg = self.cql_config
        gap = self.conservative_gap(batch["obs"], batch["next_obs"], q)  # (2, N)
        if cfg.lagrange:
            weight = self.log_lagrange_alpha.exp().clamp(0.0, 1e6)  # (N,)
            # alpha' ascends the penalty: minimise its negative, the gap held fixed.
            lagrange_loss = -(cfg.conservative_weight * weight * (gap.detach() - cfg.lagrange_threshold)).sum()
            self.lagrange_opt.zero_grad(set_to_none=True)
            lagrange_loss.backward()
            self.lagrange_opt.step()
            penalty = cfg.conservative_weight * weight.detach() * (gap - cfg.lagrange_threshold)
            extra["lagrange_alpha"] = float(weight.detach().mean())
        else:
            penalty = cfg.conservative_weight * gap
        extra.update(bellman_loss=bellman.item() / self.n_agents, cql_gap=gap.mean().item(),
                     cql_penalty=penalty.sum().item() / self.n_agents, q_data=q.mean().item())
        return bellman + penalty.sum(), q, extra

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        opts = super().optimizers()
        if self.cql_config.lagrange:
            opts["lagrange_opt"] = self.lagrange_opt
        return opts


class CQLLearner(nn.Module):
    """The offline learner: CQL for N agents on a dataset's cooperative environment reward.

    Offline learner interface (what :mod:`fisher.learn.offline` calls): ``from_datasets``,
    ``batch_size``, ``make_sampler``, ``update``, ``evaluation_actor``, ``optimizers``,
    ``save_policy``, ``updates``, ``LOG_FIELDS``, ``algorithm``.
    """

    algorithm = "cql"
    LOG_FIELDS = ("critic_loss", "bellman_loss", "cql_penalty", "cql_gap", "q_data", "actor_loss", "alpha",
                  "env_reward")

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler,
                 config: CQLConfig = CQLConfig()):
        super().__init__()
        self.config, self.n_agents, self.obs_dim = config, n_agents, obs_dim
        self.low, self.high = list(action_low), list(action_high)
        self.scaler = scaler
        self.cql = CQL(n_agents, obs_dim + 1, action_low, action_high, config)
        self.absorbing_reward = failure_reward(n_agents)
        self.updates = 0

    @classmethod
    def from_datasets(cls, config: CQLConfig, datasets: list[Dataset], n_agents: int, obs_dim: int,
                      action_low, action_high, scenario: str | None = None) -> "CQLLearner":
        """A fresh learner whose observation scaler is fitted on every state of ``datasets``
        (``scenario``, the evaluation's, is not read: CQL needs nothing of it)."""
        obs = np.concatenate([r.extras["observations"] for ds in datasets for r in ds.episodes])
        return cls(n_agents, obs_dim, action_low, action_high, ObservationScaler.fit(obs), config)

    @property
    def actor(self):
        return self.cql.actor

    @property
    def batch_size(self) -> int:
        return self.config.sac.batch_size

    def make_sampler(self, datasets: list[Dataset], seed: int) -> ReplayBuffer:
        """Every transition of ``datasets`` (absorbing states at terminations) in one buffer; its
        ``sample(batch_size)`` draws uniformly with the numpy Generator ``.rng`` (seeded by ``seed``)."""
        rows = sum(r.n_steps + int(r.terminated) for ds in datasets for r in ds.episodes)
        buf = ReplayBuffer(rows, self.n_agents, self.obs_dim, self.low, self.high, seed=seed)
        for ds in datasets:
            buf.add_dataset(ds)
        return buf

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return self.cql.optimizers()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One CQL step of every agent on a batch of ``make_sampler``'s: losses, alpha, penalty, Q."""
        reward = env_reward_with_absorbing(batch, self.absorbing_reward)
        batch = dict(batch, obs=self.scaler(batch["obs"]), next_obs=self.scaler(batch["next_obs"]))
        out = self.cql.update(batch, reward)
        out["env_reward"] = reward.mean().item()
        self.updates += 1
        return out

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Team actions (E, N, 2) for env observations (E, N, D) of E episodes."""
        return act_team(self.cql, self.scaler, obs, deterministic)

    def summary(self) -> dict:
        """What the learner took from the data beyond its scaler: nothing."""
        return {}

    def evaluation_actor(self):
        """The deterministic team policy for one batch of evaluation episodes (CQL keeps no context)."""
        return lambda obs: self.act(obs, deterministic=True)

    def save_policy(self, path, meta: dict):
        """The actors and scaler as a policy file (``cql:RUN`` loads it like any stage-1 policy)."""
        return save_policy(path, self.cql.actor, self.scaler,
                           dict(meta, algorithm=self.algorithm, n_agents=self.n_agents, obs_dim=self.obs_dim,
                                hidden=self.config.sac.hidden, layers=self.config.sac.layers))
