"""The outputs of ``fisher reproduce fig6|fig7``: ``NAME.csv`` (every evaluation of every run),
``NAME.md`` (the runs made and where each curve ends) and ``NAME.png`` (the paper's layout:
normalised-reward curves, mean +- std over seeds).

Curves are averaged on the nominal evaluation grid (every ``eval_every``
episodes): each run's curve is interpolated there, since a run evaluates at
the first episode count at or past each grid point (an episode batch can
finish several episodes at once)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fisher.experiments.reproduce import CSV_FIELDS

LATE = 3  # evaluations averaged in the "last evaluations" column (episodes 100-120 of a 120-episode run)


def write(figure: str, out: Path, rows: list[dict], quick: bool = False) -> None:
    """All three outputs of ``figure`` from its rows, into folder ``out``."""
    write_csv(rows, out / f"{figure}.csv")
    write_summary(figure, rows, out / f"{figure}.md")
    plot(figure, rows, out / f"{figure}.png", quick)


def summary(rows: list[dict]) -> list[dict]:
    """Per (algorithm, N, demonstrations): the seeds run, their normalised reward at the last
    evaluation and over the last ``LATE`` evaluations (each: mean, std over seeds), the mean over
    each run's evaluations, and the wall clock."""
    runs: dict[tuple, dict[int, list[dict]]] = {}
    for r in rows:
        runs.setdefault((r["algorithm"], r["n_agents"], r["n_demos"]), {}).setdefault(r["seed"], []).append(r)
    out = []
    order = list(ALGORITHM_LABELS)
    for (algorithm, n, k), by_seed in sorted(runs.items(), key=lambda kv: (kv[0][1], order.index(kv[0][0]), -kv[0][2])):
        last = [max(rs, key=lambda r: r["episode"]) for rs in by_seed.values()]
        final = np.array([float(r["normalised_reward"]) for r in last])
        # One evaluation is 5 episodes, and one collision moves it by ~0.5: the last few say more.
        late = np.array([np.mean([float(r["normalised_reward"])
                                  for r in sorted(rs, key=lambda r: r["episode"])[-LATE:]]) for rs in by_seed.values()])
        mean_curve = np.array([np.mean([float(r["normalised_reward"]) for r in rs]) for rs in by_seed.values()])
        out.append({"algorithm": algorithm, "n_agents": n, "n_demos": k, "seeds": sorted(by_seed),
                    "episodes": [int(r["episode"]) for r in last], "final_mean": float(final.mean()),
                    "final_std": float(final.std()), "late_mean": float(late.mean()), "late_std": float(late.std()),
                    "curve_mean": float(mean_curve.mean()),
                    "wall_s": float(sum(float(r["wall_s"]) for r in last))})
    return out


def write_summary(figure: str, rows: list[dict], path: Path) -> None:
    """``NAME.md``: which runs were made and where each curve ends (mean +- std over seeds)."""
    from fisher.sim.record import atomic_write
    lines = [f"# {figure}: the runs in this folder", "",
             "Normalised reward (expert 1, random 0) on the training evaluations; std over seeds (ddof 0).", "",
             f"| algorithm | N | demonstrations | seeds | last episode | final | last {LATE} evaluations | "
             "mean over the curve | training s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in summary(rows):
        lines.append(f"| {ALGORITHM_LABELS.get(s['algorithm'], s['algorithm'])} | {s['n_agents']} | {s['n_demos']} | "
                     f"{', '.join(map(str, s['seeds']))} | {', '.join(map(str, s['episodes']))} | "
                     f"{s['final_mean']:.2f} +- {s['final_std']:.2f} | {s['late_mean']:.2f} +- {s['late_std']:.2f} | "
                     f"{s['curve_mean']:.2f} | {s['wall_s']:.0f} |")
    with atomic_write(path) as f:
        f.write(("\n".join(lines) + "\n").encode())


def write_csv(rows: list[dict], path: Path) -> None:
    from fisher.learn.runfiles import write_log
    write_log(rows, path, CSV_FIELDS)


def curves(rows: list[dict], key: tuple[str, ...], grid: np.ndarray) -> dict[tuple, np.ndarray]:
    """Per group of ``key`` fields: the runs' normalised reward interpolated on ``grid``, (seeds, len(grid))."""
    runs: dict[tuple, dict[int, list]] = {}
    for r in rows:
        runs.setdefault(tuple(r[k] for k in key), {}).setdefault(r["seed"], []).append(r)
    out = {}
    for group, by_seed in runs.items():
        out[group] = np.stack([np.interp(grid, [r["episode"] for r in rs], [r["normalised_reward"] for r in rs])
                               for rs in by_seed.values()])
    return out


ALGORITHM_LABELS = {"madac": "MADAC", "maidac": "MAIDAC", "gail-ppo": "GAIL+PPO", "sac-ctde": "SAC+CTDE"}


def plot(figure: str, rows: list[dict], path: Path, quick: bool = False) -> None:
    """The paper's layout: fig6 one panel per N with a curve per algorithm; fig7 one panel, a curve per
    number of demonstrations; mean +- std over seeds."""
    from fisher.sim.record import atomic_write
    from fisher.sim.render import new_figure
    last = max(r["episode"] for r in rows)
    step = 1 if quick else 10
    grid = np.arange(step, last + 1, step, dtype=float)
    if figure == "fig6":
        panels = sorted({r["n_agents"] for r in rows})
        groups = curves(rows, ("n_agents", "algorithm"), grid)
        series = {n: [(ALGORITHM_LABELS[a], groups[(n, a)]) for a in ALGORITHM_LABELS if (n, a) in groups]
                  for n in panels}
        titles = {n: f"N = {n}" for n in panels}
    else:
        panels = sorted({r["n_agents"] for r in rows})
        groups = curves(rows, ("n_agents", "n_demos"), grid)
        series = {n: [(f"{k} demonstration{'s' if k > 1 else ''}", groups[(n, k)])
                      for k in sorted({g[1] for g in groups if g[0] == n}, reverse=True)] for n in panels}
        titles = {n: f"MADAC, N = {n}" for n in panels}
    fig = new_figure(figsize=(4.2 * len(panels), 3.6))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, n in zip(axes, panels):
        for label, y in series[n]:
            mean, std = y.mean(axis=0), y.std(axis=0)
            line, = ax.plot(grid, mean, label=f"{label} ({len(y)} seed{'s' if len(y) > 1 else ''})")
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
        ax.axhline(1.0, color="0.4", ls="--", lw=1)
        ax.axhline(0.0, color="0.7", ls=":", lw=1)
        ax.set_title(titles[n])
        ax.set_xlabel("training episodes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0].set_ylabel("normalised reward (expert 1, random 0)")
    fig.suptitle(f"{figure}: scenario 1{' (quick profile)' if quick else ''}; mean +- std over seeds", y=1.04)
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")
