"""Scenario pictures in the style of the paper's Fig. 5: obstacles filled grey
with their dash-dot avoidance ring, the target path in pink (start triangle,
end star), AUV start markers pointing along the start heading, equal aspect,
metres on both axes.

Matplotlib runs headless: figures are built on matplotlib.figure.Figure with
the Agg canvas, never through pyplot, so no screen or global backend state is
involved.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from fisher.eval.plots import check_figure_path, save_figure
from fisher.sim.scenarios import Layout, get_scenario, list_scenarios, sample_layout

# The "avoidance area" of Fig. 5 is drawn 15.5 m round radius-8 m obstacles.
AVOIDANCE_MARGIN_M = 7.5

TARGET_COLOR = "#e8308a"  # Fig. 5 pink
OBSTACLE_COLOR = "#707070"
RING_COLOR = "#1a1a8c"
AUV_COLORS = ("#1e8c1e", "#2b8cf0", "#f08c00", "#8c3cc8", "#b4503c", "#00a0a0", "#a0a000", "#505050")


def plot_scenario(scenario_or_layout, ax=None, n_agents: int = 2, seed: int = 0, title: str | None = None):
    """Draw a Scenario (its nominal layout) or a Layout on ax; returns ax.

    scenario_or_layout: a Scenario, a built-in name / JSON path, or a Layout.
    ax: a matplotlib Axes; None makes a new Agg-backed figure (ax.figure).
    n_agents: AUVs whose start markers are drawn (a Scenario's start rule).
    seed: generator scenarios (G1, G2) are drawn as the layout of this seed.
    """
    if isinstance(scenario_or_layout, Layout):
        layout, name = scenario_or_layout, None
    else:
        scenario = get_scenario(scenario_or_layout)
        layout = sample_layout(scenario, n_agents, np.random.default_rng(seed), randomize=False)
        name = f"Scenario {scenario.name}" + (f" (seed {seed})" if scenario.generator else "")
    if ax is None:
        fig = Figure(figsize=(5.0, 4.5))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()

    for cx, cy, r in layout.obstacles:
        ax.add_patch(Circle((cx, cy), r, facecolor=OBSTACLE_COLOR, edgecolor="none", zorder=1))
        ax.add_patch(
            Circle((cx, cy), r + AVOIDANCE_MARGIN_M, fill=False, edgecolor=RING_COLOR, linestyle="-.", lw=1.0, zorder=1)
        )

    path = layout.target_path_xy
    ax.plot(path[:, 0], path[:, 1], color=TARGET_COLOR, lw=1.8, zorder=3)
    # Triangle markers: (3 sides, style 0, rotation in degrees); 0 deg points up, so -90 points along +x.
    heading_marker = (3, 0, math.degrees(layout.start_heading_rad) - 90.0)
    ax.plot(*path[0], marker=heading_marker, ms=9, color=TARGET_COLOR, zorder=4)
    ax.plot(*path[-1], marker="*", ms=10, color=TARGET_COLOR, zorder=4)
    for i, (x, y) in enumerate(layout.auv_starts_xy):
        ax.plot(x, y, marker=heading_marker, ms=8, color=AUV_COLORS[i % len(AUV_COLORS)], zorder=4)

    # Equal aspect with every obstacle ring and start in view, plus a 5 m margin.
    pts = [path, layout.auv_starts_xy]
    for cx, cy, r in layout.obstacles:
        rr = r + AVOIDANCE_MARGIN_M
        pts.append(np.array([[cx - rr, cy - rr], [cx + rr, cy + rr]]))
    lo, hi = np.vstack(pts).min(axis=0) - 5.0, np.vstack(pts).max(axis=0) + 5.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, linestyle="--", alpha=0.4)
    if title or name:
        ax.set_title(title or name)
    return ax


def _legend_handles(n_agents: int):
    handles = [Line2D([], [], color=AUV_COLORS[i % len(AUV_COLORS)], marker=">", ls="none", label=f"AUV{i + 1} start")
               for i in range(n_agents)]
    handles += [
        Line2D([], [], color=TARGET_COLOR, lw=1.8, label="Target"),
        Patch(facecolor=OBSTACLE_COLOR, label="Obstacle"),
        Line2D([], [], color=RING_COLOR, ls="-.", label="Avoidance area"),
    ]
    return handles


def plot_all_scenarios(path, n_agents: int = 2, seed: int = 0) -> Path:
    """One figure with a panel per built-in scenario (G1/G2 drawn as the layout of seed).

    The format follows the suffix of ``path`` (.png, .pdf or .svg); the file is
    written atomically (temporary name, then rename).  Returns the path written.
    """
    path = check_figure_path(path)
    names = list_scenarios()
    cols = 3
    rows = math.ceil(len(names) / cols)
    fig = Figure(figsize=(5.0 * cols, 4.2 * rows + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, name in zip(axes, names):
        plot_scenario(name, ax=ax, n_agents=n_agents, seed=seed)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    fig.legend(handles=_legend_handles(n_agents), loc="upper center", ncol=n_agents + 3, frameon=False)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.5 / fig.get_figheight()))
    return save_figure(fig, path, dpi=100)
