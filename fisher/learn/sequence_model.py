"""What the two sequence models of stage 2 (MAIGDT, the Decision Transformer) share: input
scaling, the action box, the AdamW step on a window batch, and reading a model file back."""
from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from fisher.learn.buffers import ObservationScaler
from fisher.learn.checkpoint import load_checkpoint, load_module


class SequenceModel(nn.Module):
    """The part MAIGDT and DT share: observation scaling and action normalisation as buffers (they
    travel with the weights) and the training step.

    A subclass takes ``(n_agents, obs_dim, action_low, action_high, scaler, config)`` and defines
    ``loss_terms(batch)`` (the minimised ``loss``, the logged ``action_mse``), ``loss(batch)``,
    ``opt`` (AdamW) and an ``updates`` counter; ``config.grad_clip`` bounds the gradient's global norm."""

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler):
        super().__init__()
        if tuple(scaler.mean.shape) != (obs_dim,):
            raise ValueError(f"scaler is for observations of size {tuple(scaler.mean.shape)}, the model's are "
                             f"({obs_dim},)")
        low = torch.as_tensor(np.asarray(action_low, np.float32))
        high = torch.as_tensor(np.asarray(action_high, np.float32))
        if low.shape != (2,) or high.shape != (2,) or not bool((high > low).all()):
            raise ValueError(f"action box must be two (2,) bounds with high > low; got {action_low}, {action_high}")
        self.n_agents, self.obs_dim = int(n_agents), int(obs_dim)
        self.register_buffer("obs_mean", scaler.mean.clone())
        self.register_buffer("obs_std", scaler.std.clone())
        self.register_buffer("act_centre", (high + low) / 2.0)
        self.register_buffer("act_scale", (high - low) / 2.0)

    def scale_obs(self, s: torch.Tensor) -> torch.Tensor:
        return (s - self.obs_mean) / self.obs_std

    def normalise_action(self, a: torch.Tensor) -> torch.Tensor:
        return (a - self.act_centre) / self.act_scale

    def action_from_unit(self, u: torch.Tensor) -> torch.Tensor:
        return self.act_centre + self.act_scale * u

    @property
    def scaler(self) -> ObservationScaler:
        return ObservationScaler(self.obs_mean.cpu().numpy(), self.obs_std.cpu().numpy())

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One AdamW step on a :meth:`~fisher.learn.buffers.TrajectoryWindows.sample` batch (MAIGDT: Phi and
        the policy together); returns action_mse and grad_norm."""
        self.train()
        terms = self.loss_terms(batch)
        self.opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        norm = nn.utils.clip_grad_norm_(self.parameters(), self.config.grad_clip)
        self.opt.step()
        self.updates += 1
        return {"action_mse": terms["action_mse"].item(), "grad_norm": float(norm)}

    @torch.no_grad()
    def evaluate_loss(self, batch: dict[str, torch.Tensor]) -> float:
        """The action MSE of a batch without dropout and without a step."""
        was = self.training
        self.eval()
        out = self.loss(batch).item()
        self.train(was)
        return out

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"opt": self.opt}



class SequenceLearner(nn.Module):
    """The offline-learner side of a :class:`SequenceModel` (``self.model``): its step counter, batch
    size and optimiser, and its update, as :mod:`fisher.learn.offline` asks of a learner."""

    @property
    def updates(self) -> int:
        return self.model.updates

    @updates.setter
    def updates(self, value: int) -> None:
        self.model.updates = int(value)

    @property
    def batch_size(self) -> int:
        return self.model.config.batch_size

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        return self.model.update(batch)

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return self.model.optimizers()

def load_sequence_model(path, kind: str, label: str, config_cls, model_cls, optional_fields=frozenset()):
    """``(model in eval mode, the file's arrays)`` of a sequence-model file of ``kind``.

    ``optional_fields``: config fields a file written before they existed may lack (they read
    as their defaults).  ValueError, naming the file, for another kind of file, a config this
    version does not know, or arrays whose names or shapes do not fit the stored config."""
    arrays, meta = load_checkpoint(path, kind)
    for key in ("n_agents", "obs_dim", "config"):
        if key not in meta:
            raise ValueError(f"{path}: {label} metadata lacks {key!r}")
    known = {f.name for f in dataclasses.fields(config_cls)}
    if not isinstance(meta["config"], dict) or not known - set(optional_fields) <= set(meta["config"]) <= known:
        raise ValueError(f"{path}: {label} config fields {sorted(meta['config'])} do not match this version's "
                         f"{sorted(known)}")
    config = config_cls(**meta["config"])
    n, d = int(meta["n_agents"]), int(meta["obs_dim"])
    for key in ("model/obs_mean", "model/obs_std", "model/act_centre", "model/act_scale"):
        if key not in arrays:
            raise ValueError(f"{path}: array {key!r} missing")
    if arrays["model/obs_mean"].shape != (d,):
        raise ValueError(f"{path}: scaler of shape {arrays['model/obs_mean'].shape}, obs_dim says ({d},)")
    centre, scale = arrays["model/act_centre"], arrays["model/act_scale"]
    scaler = ObservationScaler(arrays["model/obs_mean"], np.maximum(arrays["model/obs_std"], 1e-6))
    model = model_cls(n, d, centre - scale, centre + scale, scaler, config)
    load_module("model", model, arrays, source=str(path))
    model.updates = int(meta.get("updates", 0))
    return model.eval(), arrays
