"""Learned policies behind the one policy protocol, and their files.

A policy file (``policy.safetensors``) holds the N actors' weights and the
observation scaler as arrays, and in its JSON header the algorithm, N, the
observation size, the action box and the network sizes.  :class:`LearnedPolicy`
reads only the observations (the world state is ignored), so ``rollout``,
``metrics`` and ``fisher compare`` take it as they take an expert.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from fisher.learn.buffers import ObservationScaler, with_indicator
from fisher.learn.checkpoint import load_checkpoint, load_module, module_arrays, save_checkpoint
from fisher.learn.networks import SquashedGaussianActor

POLICY_FILE = "policy.safetensors"


def save_policy(path, actor: SquashedGaussianActor, scaler: ObservationScaler, meta: dict) -> Path:
    """Write a policy file; ``meta`` must hold algorithm, n_agents, obs_dim, hidden, layers (and may hold more)."""
    arrays = module_arrays("actor", actor)
    arrays["scaler/mean"], arrays["scaler/std"] = scaler.mean.numpy(), scaler.std.numpy()
    low = (actor.centre - actor.scale).tolist()
    high = (actor.centre + actor.scale).tolist()
    return save_checkpoint(path, arrays, dict(meta, kind="policy", action_low=low, action_high=high))


def check_fits_env(name: str, n_agents: int, obs_dim: int, env) -> None:
    """ValueError unless ``env`` has the N AUVs and the observation size a learned policy was made for."""
    if env.n_agents != n_agents or env.config.obs_dim(env.n_agents) != obs_dim:
        raise ValueError(f"policy {name!r} was trained for N = {n_agents} AUVs with observations of size {obs_dim}; "
                         f"the env has N = {env.n_agents}, size {env.config.obs_dim(env.n_agents)}")


def policy_algorithm(path) -> str:
    """The algorithm (spec prefix: madac, maigdt, dt, ...) of a policy file or of a run folder's
    ``policy.safetensors``, read from its metadata."""
    path = Path(path)
    if path.is_dir():
        if not (path / POLICY_FILE).is_file():
            raise FileNotFoundError(f"{path}: no {POLICY_FILE} in this folder (has the run finished an evaluation?)")
        path = path / POLICY_FILE
    _, meta = load_checkpoint(path, ("policy", "maigdt", "dt"))
    return meta["algorithm"] if meta["kind"] == "policy" else meta["kind"]


class LearnedPolicy:
    """N decentralised actors acting on their own observations (the mean action)."""

    def __init__(self, actor: SquashedGaussianActor, scaler: ObservationScaler, meta: dict, name: str):
        self.actor, self.scaler, self.meta, self.name = actor.eval(), scaler, meta, name
        self.n_agents, self.obs_dim = int(meta["n_agents"]), int(meta["obs_dim"])

    def check_env(self, env) -> None:
        """ValueError unless the env has the policy's N, observation size and action box."""
        check_fits_env(self.name, self.n_agents, self.obs_dim, env)
        box = env.config.limits.box()
        if not np.allclose(box, (self.meta["action_low"], self.meta["action_high"]), atol=1e-6):
            raise ValueError(f"policy {self.name!r} acts in the box {self.meta['action_low']} .. "
                             f"{self.meta['action_high']}, the env's is {box[0]} .. {box[1]}")

    def reset(self, env) -> None:
        self.check_env(env)

    @torch.no_grad()
    def act(self, obs: np.ndarray, world=None) -> np.ndarray:
        """Actions (N, 2) for observations (N, D); ``world`` is not read."""
        x = self.scaler(torch.from_numpy(with_indicator(obs))[:, None, :])  # (N, 1, D + 1)
        _, _, mean = self.actor(x)
        return mean[:, 0].numpy().astype(np.float64)


def load_policy(path, name: str | None = None) -> LearnedPolicy:
    """A :class:`LearnedPolicy` from a policy file, or from a training run folder holding one."""
    path = Path(path)
    if path.is_dir():
        if not (path / POLICY_FILE).is_file():
            raise FileNotFoundError(f"{path}: no {POLICY_FILE} in this folder (has the run finished an evaluation?)")
        path = path / POLICY_FILE
    arrays, meta = load_checkpoint(path, "policy")
    for key in ("algorithm", "n_agents", "obs_dim", "hidden", "layers", "action_low", "action_high"):
        if key not in meta:
            raise ValueError(f"{path}: policy metadata lacks {key!r}")
    actor = SquashedGaussianActor(int(meta["n_agents"]), int(meta["obs_dim"]) + 1, 2, meta["action_low"],
                                  meta["action_high"], int(meta["hidden"]), int(meta["layers"]))
    load_module("actor", actor, arrays, source=str(path))
    for key in ("scaler/mean", "scaler/std"):
        if key not in arrays or arrays[key].shape != (int(meta["obs_dim"]),):
            raise ValueError(f"{path}: array {key!r} missing or not of shape ({meta['obs_dim']},)")
    scaler = ObservationScaler(arrays["scaler/mean"], arrays["scaler/std"])
    return LearnedPolicy(actor, scaler, meta, name or f"{meta['algorithm']}:{path.parent.name}")
