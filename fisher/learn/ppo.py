"""Proximal policy optimisation (Schulman et al. 2017), clipped objective with GAE, for N agents at once.

Each agent has its own actor on its own observation and its own value
function V_i(s_i), also on its own observation (decentralised; in GAIL+PPO
every agent gets the centralised discriminator's team reward, which V_i
estimates from what agent i sees).  Actors and values are agent-batched
(:mod:`fisher.learn.networks`): one optimiser step updates every agent.  The
losses are averaged over the minibatch and summed over agents, advantages are
normalised per agent, and gradients are clipped per agent (over that agent's
actor and value weights), so each agent's step is the one it would take alone.

The policy is SAC's tanh-squashed Gaussian (:class:`SquashedGaussianActor`),
so that a PPO policy is saved and loaded like a MADAC one
(:func:`fisher.learn.policy.save_policy`).  Its log-probability is evaluated on
the stored *pre-tanh* sample u, not on the action a = box(tanh u): inverting
tanh of an action near the box's edge is unstable, while log N(u; mu, sigma)
is exact.  The density of a differs from that of u by log |da/du|, which
depends on u alone, so the ratio pi_new(a) / pi_old(a) = N_new(u) / N_old(u)
exactly.  The reported entropy is that of the Gaussian over u (the squashed
density has none in closed form); with the default entropy_coef 0 it is a
diagnostic only.

Shapes: obs (N, B, D), actions and pre-tanh samples (N, B, A), log-probs,
values, advantages, returns (N, B).  Rollouts: :class:`fisher.learn.buffers.RolloutBuffer`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from fisher.learn.buffers import RolloutBuffer
from fisher.learn.networks import LOG_STD_MAX, LOG_STD_MIN, BatchedMLP, SquashedGaussianActor
from fisher.table1 import GAMMA, HIDDEN_UNITS, MLP_LAYERS


@dataclass(frozen=True)
class PPOConfig:
    """PPO's defaults: the PPO paper's MuJoCo settings (its Table 3) as CleanRL's ``ppo_continuous_action``
    uses them, gamma from Table I, networks of Table I.

    gamma 0.99, GAE lambda 0.95, clip 0.2, Adam lr 3e-4 (eps 1e-5, CleanRL's), 10 epochs of minibatches
    of 64 over each rollout of 2048 samples per agent (``rollout_steps`` 512 batch steps x 4 envs),
    value coefficient 0.5, entropy coefficient 0, gradient norm clip 0.5, advantages normalised per
    minibatch, 3-layer MLPs of 128 units.  ``initial_log_std`` 0: the first policy's pre-tanh std is 1
    (CleanRL's initial log-std), whatever the state, because the policy head starts near zero.
    """

    gamma: float = GAMMA
    gae_lambda: float = 0.95
    clip_coef: float = 0.2
    lr: float = 3e-4
    adam_eps: float = 1e-5
    epochs: int = 10
    minibatch_size: int = 64
    rollout_steps: int = 512  # T batch steps per iteration; the loop sizes its RolloutBuffer with it
    value_coef: float = 0.5
    entropy_coef: float = 0.0
    max_grad_norm: float = 0.5
    normalise_advantages: bool = True
    hidden: int = HIDDEN_UNITS
    layers: int = MLP_LAYERS
    initial_log_std: float = 0.0

    def __post_init__(self):
        checks = [("gamma", 0.0 <= self.gamma < 1.0, "in [0, 1)"), ("gae_lambda", 0.0 <= self.gae_lambda <= 1.0,
                                                                  "in [0, 1]"),
                  ("clip_coef", self.clip_coef > 0, "> 0"), ("lr", self.lr > 0, "> 0"),
                  ("adam_eps", self.adam_eps > 0, "> 0"), ("epochs", self.epochs >= 1, ">= 1"),
                  ("minibatch_size", self.minibatch_size >= 1, ">= 1"),
                  ("rollout_steps", self.rollout_steps >= 1, ">= 1"), ("value_coef", self.value_coef >= 0, ">= 0"),
                  ("entropy_coef", self.entropy_coef >= 0, ">= 0"), ("max_grad_norm", self.max_grad_norm > 0, "> 0"),
                  ("hidden", self.hidden >= 1, ">= 1"), ("layers", self.layers >= 1, ">= 1"),
                  ("initial_log_std", LOG_STD_MIN < self.initial_log_std < LOG_STD_MAX,
                   f"in ({LOG_STD_MIN}, {LOG_STD_MAX})")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"PPOConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


def gaussian_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(u; mean, exp(log_std)) summed over the action axis: (..., A) -> (...)."""
    return (-0.5 * ((u - mean) / log_std.exp()).pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of a diagonal Gaussian, (..., A) -> (...)."""
    return (log_std + 0.5 * (1.0 + math.log(2 * math.pi))).sum(-1)


def clipped_loss(logp: torch.Tensor, old_logp: torch.Tensor, advantages: torch.Tensor, clip_coef: float):
    """PPO's clipped surrogate, negated to be minimised, averaged over the last (batch) axis.

    r = exp(logp - old_logp);  L = -mean(min(r A, clip(r, 1 - eps, 1 + eps) A)).
    Also returns the approximate KL(old || new), mean((r - 1) - log r) (Schulman's
    low-variance estimator, as CleanRL), and the fraction of samples with |r - 1| > eps.
    Inputs (..., B); outputs (...), e.g. (N,) per agent for (N, B) inputs.
    """
    log_ratio = logp - old_logp
    ratio = log_ratio.exp()
    surrogate = torch.min(ratio * advantages, ratio.clamp(1.0 - clip_coef, 1.0 + clip_coef) * advantages)
    loss = -surrogate.mean(-1)
    with torch.no_grad():
        approx_kl = ((ratio - 1.0) - log_ratio).mean(-1)
        clip_fraction = ((ratio - 1.0).abs() > clip_coef).float().mean(-1)
    return loss, approx_kl, clip_fraction


def clip_grad_norm_per_member_(parameters, max_norm: float, members: int) -> torch.Tensor:
    """Scale the gradients of each member (the leading axis of every parameter) to a norm <= max_norm.

    ``torch.nn.utils.clip_grad_norm_`` would take one norm over all agents and let
    one agent's large gradient shrink every other agent's step.  Returns the
    members' norms before clipping, (G,).
    """
    grads = [p.grad for p in parameters if p.grad is not None]
    norm = torch.stack([g.reshape(members, -1).pow(2).sum(1) for g in grads]).sum(0).sqrt()
    coef = (max_norm / (norm + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(coef.view((members,) + (1,) * (g.ndim - 1)))
    return norm


class PPO(nn.Module):
    """N agents' squashed-Gaussian actors and value functions, one Adam over both."""

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, config: PPOConfig = PPOConfig()):
        super().__init__()
        self.config, self.n_agents, self.obs_dim = config, n_agents, obs_dim
        act_dim = len(action_low)
        self.actor = SquashedGaussianActor(n_agents, obs_dim, act_dim, action_low, action_high,
                                           config.hidden, config.layers)
        self.value_net = BatchedMLP(n_agents, obs_dim, 1, config.hidden, config.layers)
        with torch.no_grad():
            # CleanRL's policy-head init (std 0.01): the first policy is the same in every state,
            # mean action at the box's centre, pre-tanh std exp(initial_log_std).
            head = self.actor.net.layers[-1]
            head.weight.mul_(0.01)
            head.bias[..., :act_dim] = 0.0
            # Invert the actor's soft clamp log_std = MIN + (MAX - MIN) (tanh(z) + 1) / 2.
            z = math.atanh(2.0 * (config.initial_log_std - LOG_STD_MIN) / (LOG_STD_MAX - LOG_STD_MIN) - 1.0)
            head.bias[..., act_dim:] = z
        self.opt = torch.optim.Adam(self.parameters(), lr=config.lr, eps=config.adam_eps)
        self.updates = 0

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V_i(s_i): obs (N, B, D) -> (N, B)."""
        return self.value_net(obs).squeeze(-1)

    def evaluate(self, obs: torch.Tensor, pre_tanh: torch.Tensor):
        """Under the current weights: (log-prob of the stored pre-tanh samples (N, B), entropy (N, B), V (N, B))."""
        mean, log_std = self.actor._dist(obs)
        return gaussian_log_prob(pre_tanh, mean, log_std), gaussian_entropy(log_std), self.value(obs)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = False):
        """obs (N, B, D) -> (actions (N, B, A) in the box, pre-tanh samples u (N, B, A), log N(u) (N, B), V (N, B)).

        Store all four in the rollout; ``deterministic`` takes u = mean (the action LearnedPolicy takes).
        """
        mean, log_std = self.actor._dist(obs)
        u = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
        actions = self.actor.centre + self.actor.scale * torch.tanh(u)
        return actions, u, gaussian_log_prob(u, mean, log_std), self.value(obs)

    def update(self, rollout: RolloutBuffer, obs_fn=None) -> dict[str, float]:
        """GAE on the rollout's rewards, then ``epochs`` passes of shuffled minibatches; returns the means of
        the losses and diagnostics over all minibatches and agents.

        ``obs_fn`` maps the rollout's stored observations (..., D_env) to the networks' input (..., D)
        (GAIL+PPO: indicator and scaler); None: stored as the networks take them.  Minibatch order
        comes from torch's global RNG.
        """
        cfg, n = self.config, self.n_agents
        t, e = rollout.step, rollout.n_envs
        with torch.no_grad():
            # Bootstrap values of the observations each step led to (info["final_obs"] at resets),
            # under the same weights that gave the stored values.
            next_obs = rollout.agent_first("next_obs")
            next_v = self.value(obs_fn(next_obs) if obs_fn is not None else next_obs)  # (N, T E)
        rollout.compute_gae(next_v.transpose(0, 1).reshape(t, e, n), cfg.gamma, cfg.gae_lambda)

        sums: dict[str, float] = {}
        count = 0
        for _ in range(cfg.epochs):
            for mb in rollout.minibatches(cfg.minibatch_size, obs_fn=obs_fn):
                logp, entropy, value = self.evaluate(mb["obs"], mb["pre_tanh"])
                adv = mb["advantages"]
                if cfg.normalise_advantages and adv.shape[-1] > 1:  # per agent, over the minibatch
                    adv = (adv - adv.mean(-1, keepdim=True)) / (adv.std(-1, keepdim=True) + 1e-8)
                policy_loss, approx_kl, clip_fraction = clipped_loss(logp, mb["logp"], adv, cfg.clip_coef)
                value_loss = 0.5 * (value - mb["returns"]).pow(2).mean(-1)  # (N,), CleanRL's 0.5 (V - R)^2
                entropy = entropy.mean(-1)
                loss = (policy_loss - cfg.entropy_coef * entropy + cfg.value_coef * value_loss).sum()  # over agents
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                clip_grad_norm_per_member_(self.parameters(), cfg.max_grad_norm, n)
                self.opt.step()
                for k, v in (("policy_loss", policy_loss), ("value_loss", value_loss), ("entropy", entropy),
                             ("approx_kl", approx_kl), ("clip_fraction", clip_fraction)):
                    sums[k] = sums.get(k, 0.0) + float(v.detach().mean())
                count += 1
        self.updates += 1
        ret, val = rollout.returns[:t], rollout.values[:t]
        # 1 - Var(R - V) / Var(R): how much of the return the (pre-update) value function explained.
        explained = 1.0 - float((ret - val).var() / ret.var().clamp(min=1e-8))
        return {k: v / count for k, v in sums.items()} | {"explained_variance": explained}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"ppo_opt": self.opt}
