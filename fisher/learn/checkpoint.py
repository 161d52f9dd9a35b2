"""Checkpoints that never unpickle: one safetensors file of arrays plus JSON metadata.

A checkpoint holds named numpy arrays (weights, optimiser moments, replay
buffer, environment state, RNG states) and one JSON document (format, kind,
config, counters) stored in the safetensors header.  Files are written
atomically (temporary name, then rename), so an interrupted save leaves the
previous checkpoint intact.  :func:`load_checkpoint` says what is wrong with a
missing, corrupted, truncated or mismatched file.

Helpers flatten torch modules and optimisers into arrays and back, checking
names and shapes.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError, safe_open
from safetensors.numpy import save as save_arrays

from fisher.sim.record import atomic_write

FORMAT = "fisher-checkpoint"
FORMAT_VERSION = 1


def save_checkpoint(path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write ``arrays`` and ``meta`` (JSON-serialisable, must hold "kind") to ``path`` atomically."""
    if "kind" not in meta:
        raise ValueError("checkpoint meta must name its 'kind' (e.g. 'madac-training', 'policy')")
    doc = json.dumps(dict(meta, format=FORMAT, format_version=FORMAT_VERSION))
    blob = save_arrays({k: np.ascontiguousarray(v) for k, v in arrays.items()}, metadata={"fisher": doc})
    with atomic_write(path) as f:
        f.write(blob)
    return Path(path)


def load_checkpoint(path, kind: str | tuple[str, ...], expect: dict | None = None
                    ) -> tuple[dict[str, np.ndarray], dict]:
    """Read a checkpoint of ``kind`` (or of one of several kinds); every key of ``expect`` must
    equal the stored meta's.

    Raises FileNotFoundError for a missing file and ValueError, naming the file,
    for anything else that is wrong.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, expected a checkpoint file (.safetensors)")
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint: no such file: {path}")
    try:
        with safe_open(str(path), framework="numpy") as f:
            header = f.metadata() or {}
            arrays = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise ValueError(f"{path}: not a readable safetensors checkpoint (corrupted or truncated: {e})") from None
    try:
        meta = json.loads(header["fisher"])
    except (KeyError, json.JSONDecodeError, TypeError):
        raise ValueError(f"{path}: not a fisher checkpoint (no valid 'fisher' metadata)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else meta
        raise ValueError(f"{path}: not a fisher checkpoint (format {got!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: checkpoint format version {meta.get('format_version')!r}, "
                         f"this fisher reads {FORMAT_VERSION}")
    kinds = (kind,) if isinstance(kind, str) else tuple(kind)
    if meta.get("kind") not in kinds:
        raise ValueError(f"{path}: a {meta.get('kind')!r} checkpoint, expected "
                         f"{' or '.join(repr(k) for k in kinds)}")
    for key, want in (expect or {}).items():
        if meta.get(key) != want:
            raise ValueError(f"{path}: checkpoint has {key} = {meta.get(key)!r}, expected {want!r}")
    return arrays, meta


# ------------------------------------------------------------ torch <-> arrays
def module_arrays(prefix: str, module: torch.nn.Module) -> dict[str, np.ndarray]:
    """Parameters and buffers of ``module`` as arrays named ``prefix/name``."""
    return {f"{prefix}/{k}": v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()}


def load_module(prefix: str, module: torch.nn.Module, arrays: dict[str, np.ndarray], source="checkpoint") -> None:
    """Load ``module`` from arrays written by :func:`module_arrays`, checking names and shapes."""
    state = module.state_dict()
    for k, v in state.items():
        key = f"{prefix}/{k}"
        if key not in arrays:
            raise ValueError(f"{source}: array {key!r} missing")
        if tuple(arrays[key].shape) != tuple(v.shape):
            raise ValueError(f"{source}: array {key!r} has shape {tuple(arrays[key].shape)}, the model needs "
                             f"{tuple(v.shape)} (another number of agents, observation size or layer width?)")
        state[k] = torch.from_numpy(np.array(arrays[key])).to(v.dtype)
    module.load_state_dict(state)


def optimizer_arrays(prefix: str, opt: torch.optim.Optimizer) -> tuple[dict[str, np.ndarray], dict]:
    """An optimiser's per-parameter tensors as arrays, and the rest (hyperparameters, step) as JSON."""
    sd = opt.state_dict()
    arrays, scalars = {}, {}
    for pid, st in sd["state"].items():
        for name, value in st.items():
            if torch.is_tensor(value):
                arrays[f"{prefix}/{pid}/{name}"] = value.detach().cpu().numpy().copy()
            else:
                scalars[f"{pid}/{name}"] = value
    return arrays, {"param_groups": sd["param_groups"], "scalars": scalars}


def load_optimizer(prefix: str, opt: torch.optim.Optimizer, arrays: dict[str, np.ndarray], doc: dict,
                   source="checkpoint") -> None:
    template = opt.state_dict()
    state: dict[int, dict] = {}
    for key, value in arrays.items():
        if key.startswith(prefix + "/"):
            pid, name = key[len(prefix) + 1:].split("/", 1)
            state.setdefault(int(pid), {})[name] = torch.from_numpy(np.array(value))
    for key, value in doc["scalars"].items():
        pid, name = key.split("/", 1)
        state.setdefault(int(pid), {})[name] = value
    if len(doc["param_groups"]) != len(template["param_groups"]):
        raise ValueError(f"{source}: optimiser {prefix!r} has {len(doc['param_groups'])} parameter groups, "
                         f"expected {len(template['param_groups'])}")
    opt.load_state_dict({"state": state, "param_groups": doc["param_groups"]})


def rng_state(rng: np.random.Generator) -> dict:
    """A numpy Generator's state as JSON (PCG64's integers are exact in JSON)."""
    return rng.bit_generator.state


def set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state
