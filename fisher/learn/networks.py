"""Networks batched over agents: one module holds the weights of all N agents.

Every tensor carries a leading "member" axis G (the N agents, or 2N critics,
or 1 for a centralised discriminator): inputs are (G, B, in), outputs
(G, B, out), and one batched matrix product (``torch.baddbmm``) serves every
member, so no update loops over agents in Python.

* :class:`BatchedLinear`, :class:`BatchedMLP` (optionally with spectral norm on
  the hidden layers, per member);
* :class:`SquashedGaussianActor`: SAC's tanh-squashed Gaussian policy, mapped
  onto the env's action box;
* :class:`TwinCritic`: SAC's two Q networks for every agent, 2N members in one MLP.
"""
from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from fisher.table1 import HIDDEN_UNITS, MLP_LAYERS


class BatchedLinear(nn.Module):
    """G independent affine maps: (G, B, in) -> (G, B, out).

    Initialised like ``nn.Linear`` (uniform in +-1/sqrt(in)) for every member.
    With ``spectral_norm`` the weight of each member is divided by an estimate
    of its largest singular value (Miyato et al. 2018), so each member's map
    is about 1-Lipschitz.  The estimate advances by one power iteration per
    :meth:`power_iteration_` call (once per optimiser step); forward passes do
    not change it, so the reward and the losses of one step see the same map.
    """

    def __init__(self, members: int, in_features: int, out_features: int, spectral_norm: bool = False):
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features).uniform_(-bound, bound))
        self.spectral_norm = spectral_norm
        if spectral_norm:
            # Left/right singular vector estimates of each member's (in, out) matrix.
            self.register_buffer("_u", F.normalize(torch.randn(members, in_features), dim=1))
            self.register_buffer("_v", F.normalize(torch.randn(members, out_features), dim=1))
            for _ in range(15):  # start from a converged estimate, not a random one
                self.power_iteration_()

    @torch.no_grad()
    def power_iteration_(self) -> None:
        """One power-iteration step of the singular vector estimates (not differentiated)."""
        if self.spectral_norm:
            w = self.weight
            self._v.copy_(F.normalize(torch.einsum("gio,gi->go", w, self._u), dim=1, eps=1e-12))
            self._u.copy_(F.normalize(torch.einsum("gio,go->gi", w, self._v), dim=1, eps=1e-12))

    def effective_weight(self) -> torch.Tensor:
        """(G, in, out): the weight used in forward (spectrally normalised if enabled)."""
        w = self.weight
        if not self.spectral_norm:
            return w
        sigma = torch.einsum("gi,gio,go->g", self._u, w, self._v)
        return w / sigma[:, None, None]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.effective_weight())


class BatchedMLP(nn.Module):
    """G MLPs with ``layers`` affine layers (ReLU between): (G, B, in) -> (G, B, out).

    ``spectral_norm`` applies to the hidden layers (all but the output layer).
    """

    def __init__(self, members: int, in_features: int, out_features: int, hidden: int = HIDDEN_UNITS,
                 layers: int = MLP_LAYERS, spectral_norm: bool = False):
        super().__init__()
        if layers < 1 or hidden < 1 or members < 1:
            raise ValueError(f"BatchedMLP needs members, hidden, layers >= 1; got {members}, {hidden}, {layers}")
        sizes = [in_features] + [hidden] * (layers - 1) + [out_features]
        self.layers = nn.ModuleList(
            BatchedLinear(members, a, b, spectral_norm=spectral_norm and k < layers - 1)
            for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])))
        self.members = members

    def power_iteration_(self) -> None:
        for layer in self.layers:
            layer.power_iteration_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.layers[:-1]:
            x = F.relu(layer(x))
        return self.layers[-1](x)


LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0  # CleanRL's bounds


class SquashedGaussianActor(nn.Module):
    """N decentralised SAC actors: obs (N, B, D) -> actions (N, B, A) in the action box.

    a = low + (tanh(x) + 1) / 2 (high - low), x ~ Normal(mu(s), sigma(s)).
    ``low``/``high`` (A,): the env's box, e.g. [0, -w_max] and [v_max, w_max].
    """

    def __init__(self, n_agents: int, obs_dim: int, act_dim: int, low, high, hidden: int = HIDDEN_UNITS,
                 layers: int = MLP_LAYERS):
        super().__init__()
        self.net = BatchedMLP(n_agents, obs_dim, 2 * act_dim, hidden, layers)
        low, high = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
        self.register_buffer("scale", (high - low) / 2.0)
        self.register_buffer("centre", (high + low) / 2.0)
        self.act_dim = act_dim

    def _dist(self, obs):
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        # Soft clamp of log_std into [LOG_STD_MIN, LOG_STD_MAX], as CleanRL does.
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1.0)
        return mean, log_std

    def forward(self, obs: torch.Tensor):
        """Sample: (action (N, B, A) in the box, log_prob (N, B), mean action (N, B, A))."""
        mean, log_std = self._dist(obs)
        std = log_std.exp()
        x = mean + std * torch.randn_like(mean)
        y = torch.tanh(x)
        # log N(x) - log |d a / d x|, with d a / d x = scale (1 - tanh^2 x).
        log_prob = (-0.5 * ((x - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - torch.log(self.scale * (1.0 - y.pow(2)) + 1e-6).sum(-1)
        return self.centre + self.scale * y, log_prob, self.centre + self.scale * torch.tanh(mean)

    def normalise_action(self, action: torch.Tensor) -> torch.Tensor:
        """Actions in the box -> [-1, 1] per dimension (what critics and discriminators see)."""
        return (action - self.centre) / self.scale


class TwinCritic(nn.Module):
    """Q1 and Q2 of N agents as one 2N-member MLP: (obs (N, B, D), act (N, B, A)) -> (2, N, B)."""

    def __init__(self, n_agents: int, in_features: int, hidden: int = HIDDEN_UNITS, layers: int = MLP_LAYERS):
        super().__init__()
        self.net = BatchedMLP(2 * n_agents, in_features, 1, hidden, layers)
        self.n_agents = n_agents

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (N, B, in) -> (2, N, B)."""
        q = self.net(torch.cat([x, x], dim=0)).squeeze(-1)
        return q.view(2, self.n_agents, -1)
