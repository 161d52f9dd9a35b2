"""Trajectory and time-series plots of EpisodeRecords (the paper's Fig. 5 style).

Figures are built with matplotlib's object-oriented API on an Agg canvas, never
through pyplot: nothing is registered globally, so batch evaluation leaks no
figures and no display is needed.  When an ``ax`` is passed in, drawing goes
into the caller's figure instead (whatever its backend).
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from fisher.eval.metrics import (D_MIN_M, D_SAFE_M, LAMBDA_0_PER_AUV, consistency_series,
                                 min_distance_series, obstacle_distance_series)
from fisher.sim.record import EpisodeRecord, atomic_write

# Fig. 5 draws each obstacle (radius 8 m) inside a dashed "avoidance area" of
# radius 15.5 m: the ring is 7.5 m outside the surface.
AVOIDANCE_RING_M = 7.5
TARGET_COLOUR = "hotpink"  # Fig. 5's pink; matplotlib's "pink" is too pale on white
COLOURS = ("green", "blue", "tab:orange", "tab:purple", "tab:brown", "tab:cyan", "tab:olive", "tab:red")
LINESTYLES = ("-", "--", ":", "-.")


def _new_figure(**kwargs) -> Figure:
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 150) -> Path:
    """Save ``fig`` atomically; the format follows the suffix of ``path`` (PNG without one)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with atomic_write(path) as f:
        fig.savefig(f, format=fmt, dpi=dpi, bbox_inches="tight")
    return Path(path)


def _draw_obstacles(ax: Axes, obstacles: np.ndarray) -> None:
    for cx, cy, r in obstacles:
        ax.add_patch(Circle((cx, cy), r, facecolor="0.6", edgecolor="0.35", zorder=1))
        ax.add_patch(Circle((cx, cy), r + AVOIDANCE_RING_M, fill=False, edgecolor="0.35",
                            linestyle="--", linewidth=0.9, zorder=1))


def plot_trajectories(records_or_record: EpisodeRecord | Sequence[EpisodeRecord], ax: Axes | None = None,
                      labels: Sequence[str] | None = None, path: str | os.PathLike | None = None) -> Axes:
    """Plot AUV and target paths in the x-y plane (m), like the paper's Fig. 5.

    One record: one colour per AUV (green, blue, then a cycle).  Several
    records (e.g. controllers on one scenario): one colour per record, AUV i
    as line style i, ``labels`` naming the records (default: their
    ``controller``).  The target path (pink) is drawn once, from the longest
    record; obstacles of all records once each, as grey discs with the dashed
    avoidance ring r + 7.5 m.  Circles mark starts.

    If ``path`` is given the figure is saved there atomically.  Returns the
    axes; a figure created here is an Agg figure outside pyplot, so it needs no
    closing.
    """
    records = [records_or_record] if isinstance(records_or_record, EpisodeRecord) else list(records_or_record)
    if not records:
        raise ValueError("plot_trajectories: needs at least one record")
    if labels is None:
        labels = [r.controller or f"record {i}" for i, r in enumerate(records)]
    if len(labels) != len(records):
        raise ValueError(f"plot_trajectories: {len(labels)} labels for {len(records)} records")
    if ax is None:
        ax = _new_figure(figsize=(7.0, 5.0)).add_subplot()

    all_obstacles = np.concatenate([r.obstacles for r in records])
    _draw_obstacles(ax, np.unique(all_obstacles, axis=0) if len(all_obstacles) else all_obstacles)

    longest = max(records, key=lambda r: r.n_steps)
    ax.plot(longest.target_pos[:, 0], longest.target_pos[:, 1], color=TARGET_COLOUR, linewidth=2.0,
            label="target", zorder=3)
    ax.plot(*longest.target_pos[0], marker="*", markersize=11, color=TARGET_COLOUR, zorder=4)

    single = len(records) == 1
    colours = itertools.cycle(COLOURS)
    for rec, label in zip(records, labels):
        rec_colour = next(colours)
        for i in range(rec.n_agents):
            if single:
                colour, style, name = COLOURS[i % len(COLOURS)], "-", f"AUV{i + 1}"
            else:
                colour, style, name = rec_colour, LINESTYLES[i % len(LINESTYLES)], f"{label}: AUV{i + 1}"
            xy = rec.auv_state[:, i, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=colour, linestyle=style, linewidth=1.4, label=name, zorder=2)
            ax.plot(*xy[0], marker="o", markersize=5, color=colour, zorder=4)

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x /m")
    ax.set_ylabel("y /m")
    ax.grid(True, linestyle=":", linewidth=0.6)
    ax.legend(loc="best", fontsize="small")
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
    fig = _new_figure(figsize=(7.0, 7.0))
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


def render_world(world, layout, size_px: int = 480) -> np.ndarray:
    """An RGB frame (size_px, size_px, 3) uint8 of the world now: obstacles, the
    target's path and position, each AUV with a heading tick.  Used by
    ``TrackingEnv.render()``."""
    dpi = 100
    fig = _new_figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    _draw_obstacles(ax, world.obstacles)
    path = layout.target_path_xy
    ax.plot(path[:, 0], path[:, 1], color=TARGET_COLOUR, linewidth=1.0, alpha=0.5)
    ax.plot(*world.target_pos, marker="*", color=TARGET_COLOUR, markersize=12)
    for i, (x, y, psi) in enumerate(world.auv_state[:, :3]):
        c = COLOURS[i % len(COLOURS)]
        ax.plot(x, y, "o", color=c, markersize=5)
        ax.plot([x, x + 3 * np.cos(psi)], [y, y + 3 * np.sin(psi)], color=c, linewidth=1.5)
    centre = world.target_pos
    ax.set_xlim(centre[0] - 40, centre[0] + 40)
    ax.set_ylim(centre[1] - 40, centre[1] + 40)
    ax.set_aspect("equal")
    ax.set_title(f"t = {world.time_s:.1f} s", fontsize=9)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
