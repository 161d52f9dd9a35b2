"""Soft actor-critic (Haarnoja et al. 2018) for N agents at once.

The N actors and the 2N critics are agent-batched modules
(:mod:`fisher.learn.networks`); one :meth:`SAC.update` is one gradient step of
every agent.  Each agent's critic sees ``critic_input(obs, actions)``: its own
observation and action here (MADAC's decentralised critics); SAC+CTDE
(:mod:`fisher.learn.sac_ctde`) overrides it with the team's.  Losses are averaged over the batch and summed
over agents, so each agent's gradient is the one it would get alone.

Shapes: obs, next_obs (N, B, D) (D with the absorbing indicator), actions
(N, B, 2) in the env's units, reward (N, B).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from fisher.learn.buffers import with_indicator
from fisher.learn.networks import SquashedGaussianActor, TwinCritic
from fisher.table1 import BATCH_SIZE, GAMMA, HIDDEN_UNITS, LR_SAC, MLP_LAYERS


@dataclass(frozen=True)
class SACConfig:
    """SAC's defaults (Table I and the SAC paper): gamma 0.99, tau 0.005, lr 3e-4,
    batch 256, 3-layer MLPs of 128 units, automatic entropy tuning with target
    entropy -dim(A)."""

    gamma: float = GAMMA
    tau: float = 0.005
    lr: float = LR_SAC
    batch_size: int = BATCH_SIZE
    hidden: int = HIDDEN_UNITS
    layers: int = MLP_LAYERS
    initial_alpha: float = 1.0
    target_entropy: float | None = None  # None: -dim(A)

    def __post_init__(self):
        checks = [("gamma", 0.0 <= self.gamma < 1.0, "in [0, 1)"), ("tau", 0.0 < self.tau <= 1.0, "in (0, 1]"),
                  ("lr", self.lr > 0, "> 0"), ("batch_size", self.batch_size >= 1, ">= 1"),
                  ("hidden", self.hidden >= 1, ">= 1"), ("layers", self.layers >= 1, ">= 1"),
                  ("initial_alpha", self.initial_alpha > 0, "> 0")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"SACConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


class SAC(nn.Module):
    """N agents' actors, twin critics, target critics and entropy temperatures."""

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, config: SACConfig = SACConfig()):
        super().__init__()
        self.config, self.n_agents, self.obs_dim = config, n_agents, obs_dim
        act_dim = len(action_low)
        self.actor = SquashedGaussianActor(n_agents, obs_dim, act_dim, action_low, action_high,
                                           config.hidden, config.layers)
        self.critic = TwinCritic(n_agents, self.critic_input_dim(obs_dim, act_dim), config.hidden, config.layers)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.full((n_agents,), float(torch.log(torch.tensor(config.initial_alpha)))))
        self.target_entropy = -float(act_dim) if config.target_entropy is None else config.target_entropy
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=config.lr)

    # Decentralised critics: agent i's Q reads (s_i, a_i).  SAC+CTDE overrides both.
    def critic_input_dim(self, obs_dim: int, act_dim: int) -> int:
        return obs_dim + act_dim

    def critic_input(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return torch.cat([obs, self.actor.normalise_action(actions)], dim=-1)

    def actor_critic_input(self, obs: torch.Tensor, batch_actions: torch.Tensor,
                           policy_actions: torch.Tensor) -> torch.Tensor:
        """What agent i's critic reads in agent i's actor loss: here its own fresh action."""
        return self.critic_input(obs, policy_actions)

    def update(self, batch: dict[str, torch.Tensor], reward: torch.Tensor,
               actor_penalty=None) -> dict[str, float]:
        """One gradient step of every agent on ``batch`` (obs, actions, next_obs) with ``reward`` (N, B).

        ``actor_penalty(q_scale) -> tensor``, if given, is added to the actor's loss; ``q_scale``
        is the batch's mean |Q| of the policy's actions, detached (MADAC's optional BC term)."""
        cfg = self.config
        obs, actions = batch["obs"], batch["actions"]
        alpha = self.log_alpha.exp().detach()[:, None]  # (N, 1)

        critic_loss, q, extra = self.critic_loss(batch, reward, alpha)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # Actor: maximise min(Q1, Q2) - alpha log pi.  The critics are frozen meanwhile: their
        # weight gradients would be discarded anyway (zeroed before the next critic step).
        a, logp, _ = self.actor(obs)
        self.critic.requires_grad_(False)
        q_pi = self.critic(self.actor_critic_input(obs, actions, a)).min(dim=0).values
        actor_loss = (alpha * logp - q_pi).mean(dim=-1).sum()
        penalty = actor_penalty(q_pi.detach().abs().mean()) if actor_penalty is not None else None
        self.actor_opt.zero_grad(set_to_none=True)
        (actor_loss if penalty is None else actor_loss + penalty).backward()
        self.critic.requires_grad_(True)
        self.actor_opt.step()

        # Temperature: keep the policy's entropy near the target.
        alpha_loss = (-self.log_alpha[:, None] * (logp.detach() + self.target_entropy)).mean(dim=-1).sum()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()

        # Polyak averaging of the target critics, one fused call over all tensors.
        with torch.no_grad():
            torch._foreach_lerp_(list(self.critic_target.parameters()), list(self.critic.parameters()), cfg.tau)
        if penalty is not None:
            extra["actor_penalty"] = penalty.item() / self.n_agents
        return {"critic_loss": critic_loss.item() / self.n_agents, "actor_loss": actor_loss.item() / self.n_agents,
                "alpha": float(alpha.mean()), "q_mean": q.mean().item(), **extra}

    def critic_loss(self, batch: dict[str, torch.Tensor], reward: torch.Tensor,
                    alpha: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
        """The critics' loss (summed over agents), Q(obs, actions) (2, N, B) and extra log values.

        Soft Bellman target from the target critics (no done mask: terminal transitions lead
        to the absorbing state, whose value is learned too).  ``alpha`` (N, 1), detached.
        CQL (:mod:`fisher.learn.cql`) adds its conservative penalty here.
        """
        obs, actions, next_obs = batch["obs"], batch["actions"], batch["next_obs"]
        with torch.no_grad():
            next_a, next_logp, _ = self.actor(next_obs)
            q_next = self.critic_target(self.critic_input(next_obs, next_a)).min(dim=0).values
            target = reward + self.config.gamma * (q_next - alpha * next_logp)
        q = self.critic(self.critic_input(obs, actions))  # (2, N, B)
        return (q - target).pow(2).mean(dim=-1).sum(), q, {}

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """Actions (N, B, 2) for obs (N, B, D): sampled, or the squashed mean."""
        sample, _, mean = self.actor(obs)
        return mean if deterministic else sample

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor_opt": self.actor_opt, "critic_opt": self.critic_opt, "alpha_opt": self.alpha_opt}


@torch.no_grad()
def act_team(sac: SAC, scaler, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
    """Team actions (E, N, 2) of ``sac``'s actors for env observations (E, N, D) of E episodes
    (absorbing indicator 0, then ``scaler``): what every SAC-based learner's ``act`` is."""
    x = scaler(torch.from_numpy(with_indicator(obs)).transpose(0, 1))
    return sac.act(x, deterministic).transpose(0, 1).numpy().astype(np.float64)
