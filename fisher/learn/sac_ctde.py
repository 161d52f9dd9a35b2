"""SAC+CTDE: the paper's reward-driven baseline (centralised training, decentralised execution).

Every AUV keeps its own actor on its own observation (what it can run at
sea), but agent i's twin critics read the whole team: all N observations and
all N actions, Q_i(s_1, a_1, ..., s_N, a_N).  The reward is the environment's,
in one of the three settings of Section III (``cooperative``, ``mixed``,
``split``: the env is built with that setting and the replay buffer stores its
per-agent rewards).

Actor loss of agent i, as MADDPG: Q_i sees agent i's fresh action from its
actor and the other agents' actions from the buffer, so agent i's actor is
moved only by its own critic.  Soft Bellman targets use every agent's fresh
next action.

Termination.  The replay buffer ends a terminated episode in DAC's absorbing
state (:mod:`fisher.learn.buffers`).  With the environment's reward the
absorbing self-loop is paid :func:`~fisher.learn.evaluate.failure_reward` per
step (the reward of a team that has lost the target), the same accounting
as the evaluation's horizon return; a reward of 0 there would make ending an
episode early the best thing a penalised team can do.

Shapes: obs (N, B, D + 1) scaled with the absorbing indicator last, actions
(N, B, 2) in the env's units, rewards (N, B).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from fisher.learn.buffers import ObservationScaler
from fisher.learn.evaluate import failure_reward
from fisher.learn.sac import SAC, SACConfig, act_team


def env_reward_with_absorbing(batch: dict[str, torch.Tensor], absorbing_reward: float) -> torch.Tensor:
    """The env's reward (N, B) of a replay batch, with every absorbing self-loop (obs indicator 1)
    paid ``absorbing_reward`` (see the module's note on termination)."""
    absorbing = batch["obs"][..., -1] > 0.5
    return torch.where(absorbing, torch.full_like(batch["env_reward"], absorbing_reward), batch["env_reward"])


class CentralisedCriticSAC(SAC):
    """Agent-batched SAC whose critics read all agents' (obs, action)."""

    def critic_input_dim(self, obs_dim: int, act_dim: int) -> int:
        return self.n_agents * (obs_dim + act_dim)

    def _team(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """(N, B, D), (N, B, A) -> (B, N (D + A)): agent 0's (s, a), then agent 1's, ..."""
        x = torch.cat([obs, self.actor.normalise_action(actions)], dim=-1)
        return x.permute(1, 0, 2).reshape(x.shape[1], -1)

    def critic_input(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Every agent's critic gets the same team vector: (N, B, N (D + A))."""
        return self._team(obs, actions).expand(self.n_agents, -1, -1)

    def actor_critic_input(self, obs: torch.Tensor, batch_actions: torch.Tensor,
                           policy_actions: torch.Tensor) -> torch.Tensor:
        """Row i: the team vector with agent i's action replaced by its actor's (gradient to actor i only)."""
        n = self.n_agents
        own = torch.eye(n, dtype=torch.bool)[:, None, :, None]  # (N_critic, 1, N_agent, 1)
        # mixed[i, b, j] = policy action of j if j == i else the buffer's action of j.
        mixed = torch.where(own, policy_actions.transpose(0, 1)[None], batch_actions.transpose(0, 1)[None])
        x = torch.cat([obs.transpose(0, 1)[None].expand(n, -1, -1, -1),
                       self.actor.normalise_action(mixed)], dim=-1)  # (N, B, N, D + A)
        return x.reshape(n, x.shape[1], -1)


@dataclass(frozen=True)
class SACCTDEConfig:
    """SAC's defaults (the reward the environment pays is the run's: TrainConfig.reward_setting)."""

    sac: SACConfig = field(default_factory=SACConfig)


class SACCTDE(nn.Module):
    """The learner: centralised-critic SAC for N agents on the environment's reward."""

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler | None,
                 config: SACCTDEConfig = SACCTDEConfig()):
        super().__init__()
        self.config, self.n_agents, self.obs_dim = config, n_agents, obs_dim
        self.scaler = scaler  # set by the training loop from the first data when None
        self.sac = CentralisedCriticSAC(n_agents, obs_dim + 1, action_low, action_high, config.sac)
        self.absorbing_reward = failure_reward(n_agents)
        self.updates = 0

    algorithm = "sac-ctde"

    @property
    def actor(self):
        return self.sac.actor

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return self.sac.optimizers()

    def update(self, batch: dict[str, torch.Tensor], expert=None) -> dict[str, float]:
        """One SAC step of every agent on a replay batch (``expert`` is not used)."""
        reward = env_reward_with_absorbing(batch, self.absorbing_reward)
        batch = dict(batch, obs=self.scaler(batch["obs"]), next_obs=self.scaler(batch["next_obs"]))
        out = self.sac.update(batch, reward)
        out["env_reward"] = reward.mean().item()
        self.updates += 1
        return out

    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Team actions (E, N, 2) for env observations (E, N, D) of E episodes."""
        return act_team(self.sac, self.scaler, obs, deterministic)
