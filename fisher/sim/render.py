"""Drawing the world: the colours, the obstacle patches and ``TrackingEnv.render()``'s frame.

Shared with the plots of :mod:`fisher.eval.plots`, so that a rendered frame and
a trajectory figure look alike.
"""
from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

# Fig. 5 draws each obstacle (radius 8 m) inside a dashed "avoidance area" of
# radius 15.5 m: the ring is 7.5 m outside the surface.
AVOIDANCE_RING_M = 7.5
TARGET_COLOUR = "hotpink"  # Fig. 5's pink; matplotlib's "pink" is too pale on white
COLOURS = ("green", "blue", "tab:orange", "tab:purple", "tab:brown", "tab:cyan", "tab:olive", "tab:red")
LINESTYLES = ("-", "--", ":", "-.")


def new_figure(**kwargs) -> Figure:
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def draw_obstacles(ax: Axes, obstacles: np.ndarray) -> None:
    for cx, cy, r in obstacles:
        ax.add_patch(Circle((cx, cy), r, facecolor="0.6", edgecolor="0.35", zorder=1))
        ax.add_patch(Circle((cx, cy), r + AVOIDANCE_RING_M, fill=False, edgecolor="0.35",
                            linestyle="--", linewidth=0.9, zorder=1))


def render_world(world, layout, size_px: int = 480) -> np.ndarray:
    """An RGB frame (size_px, size_px, 3) uint8 of the world now: obstacles, the
    target's path and position, each AUV with a heading tick.  Used by
    ``TrackingEnv.render()``."""
    dpi = 100
    fig = new_figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    draw_obstacles(ax, world.obstacles)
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
