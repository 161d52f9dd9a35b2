"""MADAC: multi-agent discriminator-actor-critic (Algorithm 1, first stage of FISHER).

Each AUV i has its own SAC actor and twin critics on its own observation s_i
and action a_i (the agent-batched :class:`~fisher.learn.sac.SAC`; with
``critics="centralised"``, not in the paper, the critics read the team's
observations and actions as SAC+CTDE's do).  The reward
is not the environment's: a discriminator D, trained to tell expert (s, a)
from the replay buffer's, gives r = log D - log(1 - D).  Centralised D
(MADAC): one D over the team's concatenated (s_1, a_1, ..., s_N, a_N), the
same reward for every agent; decentralised (MAIDAC, ``centralised=False``):
D_i(s_i, a_i).  One :meth:`MADAC.update` is one discriminator step (every
``disc_every`` calls) followed by one SAC step of every agent on a fresh
policy batch relabelled with D's current reward.

Observations are standardised by an :class:`~fisher.learn.buffers.ObservationScaler`
fitted on the demonstrations, actions normalised to [-1, 1] for D and the
critics; both travel with the policy.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from fisher.learn.buffers import ObservationScaler
from fisher.learn.discriminator import Discriminator, DiscriminatorConfig
from fisher.learn.sac import SAC, SACConfig, act_team
from fisher.learn.names import CRITICS
from fisher.learn.sac_ctde import CentralisedCriticSAC


@dataclass(frozen=True)
class MADACConfig:
    """SAC and discriminator settings (the paper's defaults) and how often D is updated."""

    sac: SACConfig = field(default_factory=SACConfig)
    disc: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    disc_every: int = 1  # one discriminator step per this many SAC steps
    # "decentralised": agent i's critics read (s_i, a_i), as Algorithm 1.  "centralised" (not
    # in the paper): they read the team's (s, a), as SAC+CTDE's; the reward is the team's anyway.
    critics: str = "decentralised"
    # Behaviour cloning in the actor's loss (not in the paper): bc_weight * mean|Q| * the MSE of the
    # actors' mean action to the expert's on the expert batch's real states (TD3+BC's scaling,
    # whose weight 1 / 2.5 = 0.4).  0: off.
    bc_weight: float = 0.0

    def __post_init__(self):
        if self.disc_every < 1:
            raise ValueError(f"MADACConfig.disc_every must be >= 1, got {self.disc_every}")
        if not (self.bc_weight >= 0.0 and np.isfinite(self.bc_weight)):
            raise ValueError(f"MADACConfig.bc_weight must be a finite number >= 0, got {self.bc_weight!r}")
        if self.critics not in CRITICS:
            raise ValueError(f"MADACConfig.critics must be one of {CRITICS}, got {self.critics!r}")


class MADAC(nn.Module):
    """The learner: SAC for N agents, the discriminator and the observation scaler."""

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler,
                 config: MADACConfig = MADACConfig()):
        super().__init__()
        self.config, self.n_agents, self.obs_dim, self.scaler = config, n_agents, obs_dim, scaler
        sac = CentralisedCriticSAC if config.critics == "centralised" else SAC
        self.sac = sac(n_agents, obs_dim + 1, action_low, action_high, config.sac)  # + absorbing indicator
        self.disc = Discriminator(n_agents, obs_dim + 1, len(action_low), config.disc, gamma=config.sac.gamma)
        self.updates = 0

    @property
    def algorithm(self) -> str:
        """"madac" with the centralised discriminator, "maidac" with decentralised ones."""
        return "madac" if self.config.disc.centralised else "maidac"

    @property
    def actor(self):
        return self.sac.actor

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return dict(self.sac.optimizers(), disc_opt=self.disc.opt)

    def _scaled(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return dict(batch, obs=self.scaler(batch["obs"]), next_obs=self.scaler(batch["next_obs"]))

    def update(self, batch: dict[str, torch.Tensor], expert: dict[str, torch.Tensor]) -> dict[str, float]:
        """One MADAC step on a policy batch and an expert batch from the replay buffers."""
        batch, expert = self._scaled(batch), self._scaled(expert)
        norm = self.sac.actor.normalise_action
        out = {}
        if self.updates % self.config.disc_every == 0:
            out = self.disc.update((batch["obs"], norm(batch["actions"])), (expert["obs"], norm(expert["actions"])))
        reward = self.disc.reward(batch["obs"], norm(batch["actions"]))
        penalty = None
        if self.config.bc_weight > 0:
            def penalty(q_scale):
                # Per agent, as the actor loss (summed over agents): -Q_i + w |Q| MSE_i.
                return self.config.bc_weight * q_scale * self.n_agents * self._bc_loss(expert)
        out.update(self.sac.update(batch, reward, penalty), disc_reward=reward.mean().item(),
                   env_reward=batch["env_reward"].mean().item())
        self.updates += 1
        return out

    def _bc_loss(self, expert: dict[str, torch.Tensor]) -> torch.Tensor:
        """Squared error (normalised action units, summed over the action dimensions, averaged
        over the agents' real rows) of the actors' mean action to the expert's, on a scaled expert batch."""
        actor = self.sac.actor
        real = 1.0 - expert["obs"][..., -1]  # absorbing self-loops carry a random action: skip them
        _, _, mean = actor(expert["obs"])
        err = (actor.normalise_action(mean) - actor.normalise_action(expert["actions"])).pow(2).sum(-1)
        return (err * real).sum() / real.sum().clamp(min=1.0)

    def behaviour_cloning(self, expert_buffer, steps: int) -> float:
        """Warm start (optional, not in the paper): ``steps`` Adam steps of the actors' mean
        action towards the expert's (MSE in normalised action units) on the expert buffer's
        real states.  Returns the last loss."""
        loss = torch.zeros(())
        for _ in range(steps):
            loss = self._bc_loss(self._scaled(expert_buffer.sample(self.config.sac.batch_size)))
            self.sac.actor_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.sac.actor_opt.step()
        return float(loss.detach())

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Team actions (E, N, 2) for env observations (E, N, D) of E episodes."""
        return act_team(self.sac, self.scaler, obs, deterministic)
