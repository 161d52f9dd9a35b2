"""What every training run folder holds, shared by the online (:mod:`fisher.learn.train`) and the
offline (:mod:`fisher.learn.offline`) loops: ``log.csv``, ``curve.png``, content digests of the
data files a run reads, and configs back from their JSON form.

Every file is written atomically (temporary name, then rename), so an interrupted run never
leaves a half-written log or figure.
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import typing
from pathlib import Path

from fisher.sim.record import atomic_write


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


def from_dict(cls, doc: dict):
    """A (nested) frozen config dataclass from its ``dataclasses.asdict`` form."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in doc:
            t = hints[f.name]
            kwargs[f.name] = from_dict(t, doc[f.name]) if dataclasses.is_dataclass(t) else doc[f.name]
    return cls(**kwargs)
