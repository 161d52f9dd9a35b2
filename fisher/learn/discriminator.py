"""The discriminator of (MA)DAC: which (s, a) come from the expert?

D(s, a) = sigmoid(logit(s, a)) is the probability that (s, a) is the expert's
(SPEC.md: the paper prints GAIL's opposite sign convention; this one makes the
reward favour expert-like behaviour).  D maximises
E_expert[log D] + E_policy[log(1 - D)] (binary cross-entropy, expert label 1)
minus a gradient penalty, and the policy's reward is
r(s, a) = log D - log(1 - D) = logit(s, a).

Centralised (MADAC): one D over the concatenation of all agents' (s_i, a_i),
every agent gets the same reward.  Decentralised (MAIDAC): one D_i(s_i, a_i)
per agent.  Both are one :class:`~fisher.learn.networks.BatchedMLP` (1 or N
members) with spectral norm on the hidden layers.  Gradient penalty (Gulrajani
et al. 2017): weight x E[(||grad_x logit(x_hat)|| - 1)^2] on random
interpolates x_hat of expert and policy inputs.

Inputs: obs (N, B, D) (scaled, with the absorbing indicator), actions (N, B, 2)
normalised to [-1, 1].

The absorbing state (DAC) needs two things here that DAC's own recipe does not
give it on this task.  Room: in the scaled space the absorbing state is the
expert's mean state with the indicator 1, so a D kept near 1-Lipschitz (spectral
norm, gradient penalty) can rate it at most a couple of units below the
expert's states, above the states a drifting policy visits; D reads the
indicator multiplied by ``absorbing_indicator`` (10: far from every real
state).  Signal: a termination leaves one absorbing self-loop row in the replay
buffer, yet stands for the whole discounted tail of the episode (1 / (1 - gamma)
= 100 steps at gamma 0.99), so D's policy loss weights absorbing rows by
``absorbing_weight`` (default: that 1 / (1 - gamma), with the learner's gamma).
With DAC's plain recipe (1 and 1) a trained D gave the absorbing state a higher
reward (-0.9) than the policy's states (-2.6): losing the target paid
(``tools/probe_discriminator.py``).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from fisher.learn.networks import BatchedMLP
from fisher.table1 import GRADIENT_PENALTY, HIDDEN_UNITS, LR_SAC, MLP_LAYERS


@dataclass(frozen=True)
class DiscriminatorConfig:
    centralised: bool = True
    hidden: int = HIDDEN_UNITS
    layers: int = MLP_LAYERS
    lr: float = LR_SAC
    gradient_penalty: float = GRADIENT_PENALTY
    spectral_norm: bool = True
    absorbing_indicator: float = 10.0  # the indicator's value in D's input (DAC: 1)
    absorbing_weight: float | None = None  # weight of an absorbing row in D's policy loss; None: 1 / (1 - gamma)

    def __post_init__(self):
        if self.lr <= 0 or self.gradient_penalty < 0 or self.hidden < 1 or self.layers < 1:
            raise ValueError(f"DiscriminatorConfig: need lr > 0, gradient_penalty >= 0, hidden and layers >= 1; "
                             f"got {self}")
        if not self.absorbing_indicator > 0 or (self.absorbing_weight is not None and not self.absorbing_weight > 0):
            raise ValueError(f"DiscriminatorConfig.absorbing_indicator and absorbing_weight must be > 0, got "
                             f"{self.absorbing_indicator} and {self.absorbing_weight}")


class Discriminator(nn.Module):
    """``gamma``: the learner's discount, which sets the default weight of absorbing rows."""

    def __init__(self, n_agents: int, obs_dim: int, act_dim: int, config: DiscriminatorConfig = DiscriminatorConfig(),
                 gamma: float = 0.99):
        super().__init__()
        self.config, self.n_agents = config, n_agents
        self.absorbing_weight = 1.0 / (1.0 - gamma) if config.absorbing_weight is None else config.absorbing_weight
        members, width = (1, n_agents * (obs_dim + act_dim)) if config.centralised else (n_agents, obs_dim + act_dim)
        self.net = BatchedMLP(members, width, 1, config.hidden, config.layers, spectral_norm=config.spectral_norm)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=config.lr)

    def inputs(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """(N, B, D), (N, B, A) -> the net's input (G, B, in): the team's concatenation, or each agent's own
        (the absorbing indicator, obs[..., -1], times ``absorbing_indicator``)."""
        x = torch.cat([obs[..., :-1], obs[..., -1:] * self.config.absorbing_indicator, actions], dim=-1)
        if self.config.centralised:
            return x.permute(1, 0, 2).reshape(1, x.shape[1], -1)
        return x

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        """(G, B, in) -> (G, B)."""
        return self.net(x).squeeze(-1)

    @torch.no_grad()
    def reward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """r = log D - log(1 - D) = the logit, (N, B); the centralised D gives every agent the same."""
        r = self.logits(self.inputs(obs, actions))
        return r.expand(self.n_agents, -1) if self.config.centralised else r

    def gradient_penalty(self, x_expert: torch.Tensor, x_policy: torch.Tensor) -> torch.Tensor:
        """E[(||grad logit(x_hat)|| - 1)^2] over interpolates x_hat = eps x_E + (1 - eps) x_pi, eps ~ U(0, 1)."""
        eps = torch.rand(x_expert.shape[:-1] + (1,), dtype=x_expert.dtype)
        x_hat = (eps * x_expert + (1.0 - eps) * x_policy).requires_grad_(True)
        (grad,) = torch.autograd.grad(self.logits(x_hat).sum(), x_hat, create_graph=True)
        return (grad.norm(dim=-1) - 1.0).pow(2).mean()

    def update(self, policy: tuple[torch.Tensor, torch.Tensor], expert: tuple[torch.Tensor, torch.Tensor]) -> dict:
        """One step on (obs, actions) of policy and expert samples; returns the losses."""
        self.net.power_iteration_()
        x_pi, x_e = self.inputs(*policy), self.inputs(*expert)
        logit_pi, logit_e = self.logits(x_pi), self.logits(x_e)
        absorbing = policy[0][..., -1] > 0.5  # (N, B); a team is absorbing together
        weight = 1.0 + (self.absorbing_weight - 1.0) * absorbing[:1 if self.config.centralised else None].float()
        bce = (F.binary_cross_entropy_with_logits(logit_e, torch.ones_like(logit_e))
               + (weight * F.binary_cross_entropy_with_logits(logit_pi, torch.zeros_like(logit_pi),
                                                              reduction="none")).mean())
        gp = self.gradient_penalty(x_e, x_pi)
        loss = bce + self.config.gradient_penalty * gp
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        with torch.no_grad():
            acc = 0.5 * ((logit_e > 0).float().mean() + (logit_pi < 0).float().mean())
        return {"disc_loss": bce.item(), "grad_penalty": gp.item(), "disc_accuracy": acc.item()}
