"""A single-agent SAC written the textbook way, as the baseline of the batching benchmark.

The layout of CleanRL's ``sac_continuous_action.py``: an ``nn.Linear`` actor,
two separate Q networks and their two target copies, one Adam per group, and
Polyak averaging in a Python loop over the parameters.  Same sizes and the same
losses as :class:`fisher.learn.sac.SAC` (squashed Gaussian onto the action box,
soft Bellman target, automatic temperature), so four of these doing one update
each do the same arithmetic as one agent-batched update of N = 4.  Benchmark
only: nothing in the package uses it.
"""
import copy
import math

import torch
from torch import nn
from torch.nn import functional as F


def _mlp(inp: int, out: int, hidden: int = 128, layers: int = 3) -> nn.Sequential:
    sizes = [inp] + [hidden] * (layers - 1) + [out]
    mods = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        mods.append(nn.Linear(a, b))
        if k < layers - 1:
            mods.append(nn.ReLU())
    return nn.Sequential(*mods)


class TextbookSAC:
    def __init__(self, obs_dim: int, low, high, gamma=0.99, tau=0.005, lr=3e-4):
        act_dim = len(low)
        low, high = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
        self.scale, self.centre = (high - low) / 2, (high + low) / 2
        self.actor = _mlp(obs_dim, 2 * act_dim)
        self.qf1, self.qf2 = _mlp(obs_dim + act_dim, 1), _mlp(obs_dim + act_dim, 1)
        self.qf1_target, self.qf2_target = copy.deepcopy(self.qf1), copy.deepcopy(self.qf2)
        self.q_opt = torch.optim.Adam(list(self.qf1.parameters()) + list(self.qf2.parameters()), lr=lr)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=lr)
        self.gamma, self.tau, self.target_entropy = gamma, tau, -float(act_dim)

    def _sample(self, obs):
        mean, log_std = self.actor(obs).chunk(2, dim=-1)
        log_std = -5.0 + 3.5 * (torch.tanh(log_std) + 1.0)
        std = log_std.exp()
        x = mean + std * torch.randn_like(mean)
        y = torch.tanh(x)
        logp = (-0.5 * ((x - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - torch.log(self.scale * (1 - y.pow(2)) + 1e-6).sum(-1)
        return self.centre + self.scale * y, logp

    def _q_in(self, obs, act):
        return torch.cat([obs, (act - self.centre) / self.scale], dim=-1)

    def update(self, obs, actions, reward, next_obs):
        """One gradient step on a batch: obs, next_obs (B, D), actions (B, A), reward (B,)."""
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_a, next_logp = self._sample(next_obs)
            x = self._q_in(next_obs, next_a)
            q_next = torch.min(self.qf1_target(x), self.qf2_target(x)).squeeze(-1)
            target = reward + self.gamma * (q_next - alpha * next_logp)
        x = self._q_in(obs, actions)
        q_loss = F.mse_loss(self.qf1(x).squeeze(-1), target) + F.mse_loss(self.qf2(x).squeeze(-1), target)
        self.q_opt.zero_grad()
        q_loss.backward()
        self.q_opt.step()

        a, logp = self._sample(obs)
        x = self._q_in(obs, a)
        actor_loss = (alpha * logp - torch.min(self.qf1(x), self.qf2(x)).squeeze(-1)).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()

        alpha_loss = (-self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad()
        alpha_loss.backward()
        self.alpha_opt.step()

        with torch.no_grad():
            for net, target_net in ((self.qf1, self.qf1_target), (self.qf2, self.qf2_target)):
                for p, tp in zip(net.parameters(), target_net.parameters()):
                    tp.data.copy_(self.tau * p.data + (1 - self.tau) * tp.data)
        return q_loss.item(), actor_loss.item()
