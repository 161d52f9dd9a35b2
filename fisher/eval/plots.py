"""Trajectory and time-series plots of EpisodeRecords (the paper's Fig. 5 style).

Figures are built with matplotlib's object-oriented API on an Agg canvas, never
through pyplot: nothing is registered globally, so batch evaluation leaks no
figures and no display is needed.  When an ``ax`` is passed in, drawing goes
into the caller's figure instead (whatever its backend).
"""
from __future__ import annotations

import itertools
import os
import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from fisher.eval.metrics import consistency_series, min_distance_series, obstacle_distance_series
from fisher.sim.record import EpisodeRecord, atomic_write
from fisher.table1 import D_MIN_M, D_SAFE_M
from fisher.table1 import LAMBDA0_PER_AGENT as LAMBDA_0_PER_AUV
from fisher.sim.render import AVOIDANCE_RING_M, COLOURS, LINESTYLES, TARGET_COLOUR, draw_obstacles, new_figure

FIGURE_FORMATS = ("png", "pdf", "svg")
LEGEND_WRAP_CHARS = 44  # a legend line below a 5-inch panel, in small type


def check_figure_path(path: str | os.PathLike) -> Path:
    """``path`` as a Path if a figure can be written there: a suffix of
    :data:`FIGURE_FORMATS`, not a folder, its parent folder existing."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"figure path {str(path)!r} is a folder; give a file name")
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure path {str(path)!r} must end in one of {['.' + f for f in FIGURE_FORMATS]}")
    if not path.parent.is_dir():
        raise ValueError(f"figure path {str(path)!r}: folder {str(path.parent)!r} does not exist")
    return path


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 150) -> Path:
    """Save ``fig`` atomically; the format follows the suffix of ``path`` (see :func:`check_figure_path`)."""
    path = check_figure_path(path)
    fmt = path.suffix.lstrip(".").lower()
    with atomic_write(path) as f:
        fig.savefig(f, format=fmt, dpi=dpi, bbox_inches="tight")
    return Path(path)


def plot_trajectories(records_or_record: EpisodeRecord | Sequence[EpisodeRecord], ax: Axes | None = None,
                      labels: Sequence[str] | None = None, path: str | os.PathLike | None = None,
                      legend: str = "inside") -> Axes:
    """Plot AUV and target paths in the x-y plane (m), like the paper's Fig. 5.

    One record: one colour per AUV (green, blue, then a cycle).  Several
    records (e.g. controllers on one scenario): one colour per record, AUV i
    as line style i (the legend names each once), ``labels`` naming the records (default: their
    ``controller``).  The target path (pink) is drawn once, from the longest
    record; obstacles of all records once each, as grey discs with the dashed
    avoidance ring r + 7.5 m.  Circles mark starts.  ``legend``: "inside"
    (where it covers least) or "below" (under the axes, clear of the paths:
    for panels of a figure).

    If ``path`` is given the figure is saved there atomically.  Returns the
    axes; a figure created here is an Agg figure outside pyplot, so it needs no
    closing.
    """
    if legend not in ("inside", "below"):
        raise ValueError(f"plot_trajectories: legend must be 'inside' or 'below', not {legend!r}")
    records = [records_or_record] if isinstance(records_or_record, EpisodeRecord) else list(records_or_record)
    if not records:
        raise ValueError("plot_trajectories: needs at least one record")
    if labels is None:
        labels = [r.controller or f"record {i}" for i, r in enumerate(records)]
    if len(labels) != len(records):
        raise ValueError(f"plot_trajectories: {len(labels)} labels for {len(records)} records")
    if ax is None:
        ax = new_figure(figsize=(7.0, 5.0)).add_subplot()

    all_obstacles = np.concatenate([r.obstacles for r in records])
    draw_obstacles(ax, np.unique(all_obstacles, axis=0) if len(all_obstacles) else all_obstacles)

    longest = max(records, key=lambda r: r.n_steps)
    ax.plot(longest.target_pos[:, 0], longest.target_pos[:, 1], color=TARGET_COLOUR, linewidth=2.0,
            label="target", zorder=3)
    ax.plot(*longest.target_pos[0], marker="*", markersize=11, color=TARGET_COLOUR, zorder=4)

    single = len(records) == 1
    colours = itertools.cycle(COLOURS)
    keys = []  # several records: one legend entry per record (its colour) and one per AUV (its line style)
    for rec, label in zip(records, labels):
        rec_colour = next(colours)
        keys.append(Line2D([], [], color=rec_colour, linewidth=1.4, label=label))
        for i in range(rec.n_agents):
            if single:
                colour, style, name = COLOURS[i % len(COLOURS)], "-", f"AUV{i + 1}"
            else:
                colour, style, name = rec_colour, LINESTYLES[i % len(LINESTYLES)], "_nolegend_"
            xy = rec.auv_state[:, i, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=colour, linestyle=style, linewidth=1.4, label=name, zorder=2)
            ax.plot(*xy[0], marker="o", markersize=5, color=colour, zorder=4)
    if not single:
        keys += [Line2D([], [], color="0.3", linestyle=LINESTYLES[i % len(LINESTYLES)], linewidth=1.4,
                        label=f"AUV{i + 1}") for i in range(max(r.n_agents for r in records))]

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x /m")
    ax.set_ylabel("y /m")
    ax.grid(True, linestyle=":", linewidth=0.6)
    handles, _ = ax.get_legend_handles_labels()
    handles += [] if single else keys
    if len(all_obstacles):
        # The obstacle patches carry no label (render frames share them): name them in the legend here.
        handles += [Patch(facecolor="0.6", edgecolor="0.35", label="obstacle"),
                    Line2D([], [], color="0.35", linestyle="--", linewidth=0.9,
                           label=f"avoidance ring (+{AVOIDANCE_RING_M:g} m)")]
    if legend == "below":
        # Long row labels (a DAgger chain's settings) would widen the legend past the panel's width:
        # wrapped, in one column.
        wide = max(len(h.get_label()) for h in handles) > LEGEND_WRAP_CHARS // 2
        for h in handles:
            h.set_label(textwrap.fill(h.get_label(), LEGEND_WRAP_CHARS))
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1 if wide else 2,
                  fontsize="small")
    else:
        ax.legend(handles=handles, loc="best", fontsize="small")
    if path is not None:
        save_figure(ax.figure, path)
    return ax


def plot_time_series(record: EpisodeRecord, path: str | os.PathLike | None = None, *,
                     d_min: float = D_MIN_M, d_safe: float = D_SAFE_M, lambda_0: float | None = None) -> Figure:
    """Three panels against time (s): min-distance to the target (with d_min),
    consistency lambda (with lambda_0, default 50 N) and the smallest
    obstacle-surface distance (with d_safe; steps closer than d_safe shaded).

    The series are those of :mod:`fisher.eval.metrics`, over steps k = 1..T.
    The consistency panel is left empty for N = 1, the obstacle panel says so
    when there are no obstacles.  Saved atomically if ``path`` is given.
    """
    t = record.t_s[1:]
    dmin = min_distance_series(record)  # raises for T = 0
    fig = new_figure(figsize=(7.0, 7.0))
    ax_d, ax_l, ax_o = fig.subplots(3, 1, sharex=True)

    ax_d.plot(t, dmin, color="black", linewidth=1.2, label="min-distance")
    ax_d.axhline(d_min, color="tab:red", linestyle="--", linewidth=1.0, label=f"d_min = {d_min:g} m")
    ax_d.set_ylabel("min-distance /m")

    if record.n_agents >= 2:
        lam0 = LAMBDA_0_PER_AUV * record.n_agents if lambda_0 is None else lambda_0
        ax_l.plot(t, consistency_series(record), color="black", linewidth=1.2, label="lambda")
        ax_l.axhline(lam0, color="tab:red", linestyle="--", linewidth=1.0, label=f"lambda_0 = {lam0:g}")
    else:
        ax_l.text(0.5, 0.5, "N = 1: no consistency", transform=ax_l.transAxes, ha="center", va="center")
    ax_l.set_ylabel("consistency")

    if record.n_obstacles:
        dobs = obstacle_distance_series(record)
        ax_o.plot(t, dobs, color="black", linewidth=1.2, label="obstacle-surface distance")
        ax_o.axhline(d_safe, color="tab:red", linestyle="--", linewidth=1.0, label=f"d_safe = {d_safe:g} m")
        if np.any(dobs < d_safe):
            ax_o.fill_between(t, 0, 1, where=dobs < d_safe, transform=ax_o.get_xaxis_transform(),
                              color="tab:red", alpha=0.15, step="mid", label="danger")
    else:
        ax_o.text(0.5, 0.5, "no obstacles", transform=ax_o.transAxes, ha="center", va="center")
    ax_o.set_ylabel("obstacle distance /m")
    ax_o.set_xlabel("t /s")

    for ax in (ax_d, ax_l, ax_o):
        ax.grid(True, linestyle=":", linewidth=0.6)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="small")
    ax_d.set_title(f"{record.scenario} | {record.controller or 'unknown controller'} | N = {record.n_agents}")
    if path is not None:
        save_figure(fig, path)
    return fig
