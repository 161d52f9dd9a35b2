"""What every training run folder holds, shared by the online (:mod:`fisher.learn.train`) and the
offline (:mod:`fisher.learn.offline`) loops: ``log.csv``, ``curve.png``, file and content digests
of the data files a run reads, and configs back from their JSON form.

Every file is written atomically (temporary name, then rename), so an interrupted run never
leaves a half-written log or figure.
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import typing
from pathlib import Path

from fisher.data.dataset import dataset_digest
from fisher.sim.batch import MAX_SEED
from fisher.sim.record import atomic_write

# Env seeds of training run ``seed``: SEED_STRIDE * (seed + 1) + k for its k-th episode (or batch
# row), so they never meet the evaluation seeds (100000 on) nor another run seed's episodes.
SEED_STRIDE = 1_000_000
MAX_RUN_SEED = MAX_SEED // SEED_STRIDE - 2  # the largest run seed whose env seeds stay below MAX_SEED

# What a run folder holds before its first checkpoint (and atomic_write's temporary files):
# a folder with anything else in it is not a run folder and is never cleared.
RUN_FILES = ("config.json", "log.csv", "curve.png", "policy.safetensors", "policy_best.safetensors")


def training_env_seed(run_seed: int, k: int) -> int:
    """The env seed of episode (or batch row) ``k`` of training run ``run_seed``."""
    return SEED_STRIDE * (run_seed + 1) + k


def check_run_seed(seed, owner: str) -> None:
    """ValueError unless ``seed`` is a run seed whose env seeds fit (0 <= seed <= MAX_RUN_SEED)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_RUN_SEED:
        raise ValueError(f"{owner}.seed must be an integer in [0, {MAX_RUN_SEED}], got {seed!r}")


def write_json(doc: dict, path: Path) -> None:
    """``doc`` as indented JSON, written atomically."""
    with atomic_write(path) as f:
        f.write((json.dumps(doc, indent=2) + "\n").encode())


def config_differences(stored: dict, wanted: dict, prefix: str = "") -> list[str]:
    """Where the config a run folder was made with differs from the one asked for, as
    ``"key: stored X, asked Y"`` lines over nested dicts (JSON forms: tuples compare as lists)."""
    wanted = json.loads(json.dumps(wanted))
    out = []
    for key in sorted(set(stored) | set(wanted)):
        a, b = stored.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += config_differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: stored {a!r}, asked {b!r}")
    return out


def check_same_config(stored: dict, wanted: dict, out: Path) -> None:
    """ValueError if the run in ``out`` was made with another config than ``wanted``: an
    experiment never reports a run of other settings (a --quick one, another budget) as its own."""
    diff = config_differences(stored, wanted)
    if diff:
        raise ValueError(f"run folder {str(out)!r} holds a run of other settings ({'; '.join(diff[:6])}"
                         f"{'; ...' if len(diff) > 6 else ''}); give the experiment another folder")


def clear_unstarted_run(out: Path) -> None:
    """Empty a run folder stopped before its first checkpoint (it holds nothing to keep).
    ValueError if it holds anything a run does not write: a mistyped path never deletes data."""
    out = Path(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise ValueError(f"run folder {str(out)!r} is a file")
    others = [p.name for p in out.iterdir()
              if not (p.is_file() and (p.name in RUN_FILES or (p.name.startswith(".") and p.name.endswith(".tmp"))))]
    if others:
        raise ValueError(f"run folder {str(out)!r} has no checkpoint but holds {sorted(others)[:5]}, which a run "
                         "does not write; not clearing it")
    for p in out.iterdir():
        p.unlink()


def write_log(rows: list[dict], path: Path, fields: tuple[str, ...]) -> None:
    """The log rows as CSV with the columns ``fields`` (in that order)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    with atomic_write(path) as f:
        f.write(buf.getvalue().encode())


def plot_curve(rows: list[dict], path: Path, title: str, x: str = "episode",
               xlabel: str = "training episodes") -> None:
    """The normalised reward of every evaluation row against ``rows[k][x]``, with the expert (1)
    and random (0) levels, as a PNG."""
    from fisher.sim.render import new_figure
    fig = new_figure(figsize=(6.0, 4.0))
    ax = fig.add_subplot()
    ax.axhline(1.0, color="0.4", ls="--", lw=1, label="expert (demonstrations)")
    ax.axhline(0.0, color="0.7", ls=":", lw=1, label="random actions")
    if rows:
        ax.plot([r[x] for r in rows], [r["normalised_reward"] for r in rows], "o-", color="tab:blue",
                label="learned policy (deterministic)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("normalised reward")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex): a resumed run checks its data is the data it began with."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def dataset_entry(path) -> dict:
    """What a run's checkpoint keeps of one of its data files (an offline dataset or a MADAC run's
    demonstrations): where it was, the file's SHA-256 and the digest of what it holds
    (:func:`fisher.data.dataset.dataset_digest`)."""
    return {"path": str(Path(path).resolve()), "sha256": file_digest(path), "content_sha256": dataset_digest(path)}


def same_dataset(path, stored: dict) -> bool:
    """True if the file at ``path`` holds the dataset of the checkpoint's entry ``stored``: the same
    file, or the same episodes and metadata recorded again (runs stored before the content digest
    existed compare files only)."""
    if file_digest(path) == stored["sha256"]:
        return True
    return "content_sha256" in stored and dataset_digest(path) == stored["content_sha256"]


def from_dict(cls, doc: dict):
    """A (nested) frozen config dataclass from its ``dataclasses.asdict`` form as JSON gives it
    back (lists restored to tuples)."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in doc:
            t, v = hints[f.name], doc[f.name]
            if dataclasses.is_dataclass(t):
                v = from_dict(t, v)
            elif isinstance(v, list):
                v = tuple(v)
            kwargs[f.name] = v
    return cls(**kwargs)
