"""GAIL+PPO: generative adversarial imitation (Ho & Ermon 2016) with an on-policy PPO learner (Fig. 6's baseline).

The discriminator is MADAC's (:class:`~fisher.learn.discriminator.Discriminator`,
centralised by default over the team's (s_1, a_1, ..., s_N, a_N), with the
same gradient penalty and spectral norm), so that Fig. 6 compares an
on-policy learner with an off-policy one under the same D and the same
reward r = log D - log(1 - D) = logit(s, a).  The learner is
:class:`~fisher.learn.ppo.PPO` for N agents, each acting on its own
observation.

One iteration (:meth:`GAILPPO.update`) on a full rollout of T batch steps x E
episodes:

1. ``disc_steps_per_iteration`` discriminator steps, each on
   ``disc_batch_size`` random (s, a) of the rollout against as many of the expert's;
2. the rollout's rewards are replaced by the updated D's logit of every (s, a);
3. PPO: GAE on those rewards (terminations do not bootstrap, truncations and
   the rollout's end do, from V of the true last observation), then the
   clipped-objective epochs.

Observations are standardised by an :class:`~fisher.learn.buffers.ObservationScaler`
fitted on the demonstrations and carry MADAC's absorbing indicator (always 0
here: the on-policy learner handles terminations in GAE, not with absorbing
states), so the actor has MADAC's input layout and is saved by
:func:`fisher.learn.policy.save_policy` and loaded by ``load_policy`` unchanged.
Actions are normalised to [-1, 1] for D.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from fisher.learn.buffers import ObservationScaler, RolloutBuffer
from fisher.learn.discriminator import Discriminator, DiscriminatorConfig
from fisher.learn.ppo import PPO, PPOConfig
from fisher.table1 import BATCH_SIZE


@dataclass(frozen=True)
class GAILPPOConfig:
    """PPO and discriminator settings, and the discriminator's share of an iteration.

    ``disc_steps_per_iteration`` 8 at ``disc_batch_size`` 256 (Table I's batch): about one pass
    over a default rollout of 2048 (s, a) per iteration, as GAIL implementations take one or a few
    discriminator passes per policy iteration (Ho & Ermon: one step per TRPO iteration).
    """

    ppo: PPOConfig = field(default_factory=PPOConfig)
    disc: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    disc_steps_per_iteration: int = 8
    disc_batch_size: int = BATCH_SIZE

    def __post_init__(self):
        for name in ("disc_steps_per_iteration", "disc_batch_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"GAILPPOConfig.{name} must be an integer >= 1, got {v!r}")


class GAILPPO(nn.Module):
    """The learner: PPO for N agents, the discriminator and the observation scaler."""

    algorithm = "gail-ppo"

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler,
                 config: GAILPPOConfig = GAILPPOConfig()):
        super().__init__()
        self.config, self.n_agents, self.obs_dim, self.scaler = config, n_agents, obs_dim, scaler
        self.ppo = PPO(n_agents, obs_dim + 1, action_low, action_high, config.ppo)  # + absorbing indicator
        self.disc = Discriminator(n_agents, obs_dim + 1, len(action_low), config.disc)

    @property
    def actor(self):
        return self.ppo.actor

    @property
    def updates(self) -> int:
        """PPO iterations taken (restored from a checkpoint by assignment)."""
        return self.ppo.updates

    @updates.setter
    def updates(self, value: int) -> None:
        self.ppo.updates = int(value)

    def network_obs(self, obs: torch.Tensor) -> torch.Tensor:
        """Env observations (..., D) -> the networks' input (..., D + 1): indicator 0, then scaled."""
        return self.scaler(torch.cat([obs, obs.new_zeros(obs.shape[:-1] + (1,))], dim=-1))

    def _agent_first(self, obs: np.ndarray) -> torch.Tensor:
        return self.network_obs(torch.as_tensor(np.asarray(obs, np.float32)).transpose(0, 1))

    @torch.no_grad()
    def explore(self, obs: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Sampled team actions (E, N, 2) for env observations (E, N, D), and what the rollout stores
        with them: pre_tanh (E, N, 2), logp (E, N), value (E, N) (keywords of ``RolloutBuffer.add``)."""
        actions, u, logp, value = self.ppo.act(self._agent_first(obs))
        extras = {"pre_tanh": u.transpose(0, 1).numpy(), "logp": logp.T.numpy(), "value": value.T.numpy()}
        return actions.transpose(0, 1).numpy().astype(np.float64), extras

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Team actions (E, N, 2) for env observations (E, N, D) of E episodes (MADAC.act's contract)."""
        actions, _, _, _ = self.ppo.act(self._agent_first(obs), deterministic)
        return actions.transpose(0, 1).numpy().astype(np.float64)

    def update(self, rollout: RolloutBuffer, expert_sampler) -> dict[str, float]:
        """One GAIL+PPO iteration on a rollout of env observations; rewrites ``rollout.rewards``.

        ``expert_sampler.sample(B)`` -> dict with obs (N, B, D + 1) (unscaled, with the absorbing
        indicator) and actions (N, B, 2) in the env's units: the expert ReplayBuffer that MADAC's
        loop fills with ``add_dataset``.  (Its absorbing self-loops, one per terminated
        demonstration, are a negligible share of its rows; the policy's data has none.)
        """
        cfg = self.config
        norm = self.ppo.actor.normalise_action
        t, e, n = rollout.step, rollout.n_envs, self.n_agents
        obs = self.network_obs(rollout.agent_first("obs"))  # (N, T E, D + 1)
        actions = norm(rollout.agent_first("actions"))
        out: dict[str, float] = {}
        for _ in range(cfg.disc_steps_per_iteration):
            idx = torch.randint(obs.shape[1], (cfg.disc_batch_size,))
            expert = expert_sampler.sample(cfg.disc_batch_size)
            stats = self.disc.update((obs[:, idx], actions[:, idx]), (self.scaler(expert["obs"]),
                                                                      norm(expert["actions"])))
            for k, v in stats.items():
                out[k] = out.get(k, 0.0) + v / cfg.disc_steps_per_iteration
        # The learning signal: D's logit of every (s, a) of the rollout, replacing the env's reward.
        reward = self.disc.reward(obs, actions)  # (N, T E)
        rollout.rewards[:t] = reward.transpose(0, 1).reshape(t, e, n)
        out.update(self.ppo.update(rollout, obs_fn=self.network_obs), disc_reward=reward.mean().item())
        return out

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return dict(self.ppo.optimizers(), disc_opt=self.disc.opt)
