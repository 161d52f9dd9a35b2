"""The CSV, Markdown table and figures of the stage-2 experiments (:mod:`fisher.experiments.stage2`).

Tables: a learner's row is the mean +- std over its training seeds of each
seed's mean over the evaluation episodes (SPEC: results as mean +- std across
seeds); an expert's row (no training seed) is the mean +- std over the
episodes.  "full" counts the episodes that ran to the time limit.
"""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from fisher.eval.metrics import METRIC_KEYS

METRIC_HEADERS = {"min_distance_mean": "E(min-d) /m", "min_distance_std": "Std(min-d) /m",
                  "consistency_mean": "E(consistency)", "consistency_std": "Std(consistency)",
                  "min_obstacle_distance": "min obstacle d /m", "danger_time_s": "danger time /s"}
ALGORITHM_LABELS = {"maigdt": "MAIGDT", "cql": "CQL"}
ALGORITHM_COLOURS = {"maigdt": "C0", "cql": "C3"}  # one colour per learner; the dataset is the line style


def _mean_std(values) -> tuple[float, float]:
    from fisher.experiments.stage2 import mean_std
    return mean_std(values)


def _fmt(mean: float, std: float, digits: int = 2) -> str:
    if math.isinf(mean):
        return "inf" if mean > 0 else "-inf"
    return f"{mean:.{digits}f} +- {std:.{digits}f}" if not math.isnan(std) else f"{mean:.{digits}f} +- nan"


def _seed_list(seeds) -> str:
    """Training seeds as a row's cell: sorted, space-separated ("0 1 2")."""
    return " ".join(str(s) for s in sorted(set(seeds)))


def controller_rows(docs, keys) -> list[dict]:
    """One row per group of evaluations sharing ``keys`` (fields of EvalSpec, e.g. condition, N, label):
    each metric's mean and std (over seeds for learners, over episodes for experts), full episodes."""
    groups: dict[tuple, list[dict]] = {}
    for doc in docs:
        groups.setdefault(tuple(doc["spec"][k] for k in keys), []).append(doc)
    rows = []
    for group, members in groups.items():
        learner = members[0]["spec"]["seed"] is not None
        row = dict(zip(keys, group), seeds=len(members) if learner else 0,
                   training_seeds=_seed_list(m["spec"]["seed"] for m in members) if learner else "",
                   episodes=sum(len(m["episodes"]) for m in members),
                   full=sum(e["ending"] == "time_limit" for m in members for e in m["episodes"]))
        for key in METRIC_KEYS:
            if learner:
                per_seed = [_mean_std(e[key] for e in m["episodes"])[0] for m in members]
                row[key], row[key + "_sd"] = _mean_std(per_seed)
            else:
                row[key], row[key + "_sd"] = _mean_std(e[key] for m in members for e in m["episodes"])
        rows.append(row)
    return rows


def pool_rows(tables: list[list[dict]], keys: tuple[str, ...]) -> list[dict]:
    """Rows of :func:`controller_rows` from tables of disjoint training seeds, pooled into one table.

    A learner's rows sharing ``keys`` (e.g. condition, N, label) are combined as if their seeds had
    been one group: the mean of the per-seed means weighted by seeds, and the population std from
    each row's (mean, std) pair (E[x^2] - E[x]^2); episodes and full episodes add.  A ValueError
    where two tables' rows name the same training seed (rows of tables written before rows named
    their seeds cannot be checked; the pooled row then names none).  An expert's row (seeds 0:
    the same episodes in every table) is taken from the first table holding it, and a ValueError
    is raised where another table's copy differs (other layouts or another expert)."""
    pooled: dict[tuple, dict] = {}
    for table in tables:
        for r in table:
            key = tuple(r[k] for k in keys)
            if key not in pooled:
                pooled[key] = dict(r)
                continue
            have = pooled[key]
            if (r["seeds"] == 0) != (have["seeds"] == 0):
                raise ValueError(f"row {key}: an expert's row in one table and a learner's in another")
            if r["seeds"] == 0:
                off = [m for m in METRIC_KEYS if not math.isclose(r[m], have[m], rel_tol=1e-9, abs_tol=1e-9)]
                if off or r["episodes"] != have["episodes"]:
                    raise ValueError(f"row {key}: the expert's episodes differ between the tables "
                                     f"({off or 'episodes'})")
                continue
            n1, n2 = have["seeds"], r["seeds"]
            merged = dict(have, seeds=n1 + n2, episodes=have["episodes"] + r["episodes"],
                          full=have["full"] + r["full"])
            if "training_seeds" in have and "training_seeds" in r:
                a, b = have["training_seeds"].split(), r["training_seeds"].split()
                if set(a) & set(b):
                    raise ValueError(f"row {key}: training seed(s) {' '.join(sorted(set(a) & set(b)))} in more "
                                     "than one table; pool tables of disjoint seeds only")
                merged["training_seeds"] = _seed_list(int(x) for x in a + b)
            else:
                merged.pop("training_seeds", None)
            for m in METRIC_KEYS:
                mean = (n1 * have[m] + n2 * r[m]) / (n1 + n2)
                square = (n1 * (have[m + "_sd"] ** 2 + have[m] ** 2) + n2 * (r[m + "_sd"] ** 2 + r[m] ** 2)) / (n1 + n2)
                merged[m], merged[m + "_sd"] = mean, math.sqrt(max(square - mean ** 2, 0.0))
            pooled[key] = merged
    return list(pooled.values())


def write_csv(rows: list[dict], path: Path) -> None:
    """The rows as CSV, columns in the order they first appear (missing cells empty)."""
    from fisher.learn.runfiles import write_log
    write_log(rows, path, tuple(dict.fromkeys(k for r in rows for k in r)))


def _write_text(path: Path, text: str) -> None:
    from fisher.sim.record import atomic_write
    with atomic_write(path) as f:
        f.write(text.encode())


def metrics_markdown(rows: list[dict], lead: tuple[str, ...]) -> str:
    """Rows of :func:`controller_rows` as a Markdown table.  A learner's row gives its number of
    training seeds; with one seed it shows that seed's means alone (a spread over one seed is none)."""
    head = list(lead) + [METRIC_HEADERS[k] for k in METRIC_KEYS] + ["full episodes", "training seeds"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        one = r["seeds"] == 1
        cells = [str(r[k]) for k in lead] + [f"{r[k]:.2f}" if one and math.isfinite(r[k]) else _fmt(r[k], r[k + "_sd"])
                                             for k in METRIC_KEYS]
        lines.append("| " + " | ".join(cells + [f"{r['full']}/{r['episodes']}", str(r["seeds"] or "-")]) + " |")
    return "\n".join(lines)


def _first_record(out: Path, name: str):
    from fisher.sim.record import EpisodeRecord
    return EpisodeRecord.load(out / "evals" / f"{name}_first.npz")


def _trajectory_figure(panels: list[tuple[str, list, list[str]]], path: Path, title: str) -> None:
    """One panel per (title, records, labels); a panel with no record yet (its evaluations not done:
    a part of the grid) is left out, and with none at all no figure is written."""
    from fisher.eval.plots import plot_trajectories
    from fisher.sim.record import atomic_write
    from fisher.sim.render import new_figure
    panels = [panel for panel in panels if panel[1]]
    if not panels:
        return
    cols = min(len(panels), 3)
    rows = int(math.ceil(len(panels) / cols))
    # ~10 characters per inch of width at the title's size: the options' notes wrap instead of running off,
    # and the figure grows by their lines (constrained layout takes the title's room from the panels)
    lines = textwrap.wrap(title, width=int(10 * 5.0 * cols))
    # constrained layout leaves room under each panel for its legend
    fig = new_figure(figsize=(5.0 * cols, 6.4 * rows + 0.2 * len(lines)), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, (name, records, labels) in zip(axes, panels):
        plot_trajectories(records, ax=ax, labels=labels, legend="below")
        ax.set_title(name)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    fig.suptitle("\n".join(lines), y=1.0, va="bottom")
    with atomic_write(path) as f:
        fig.savefig(f, format="png", dpi=110, bbox_inches="tight")


def write(experiment: str, out: Path, result: dict, quick: bool) -> None:
    {"fig8": _fig8, "fig9": _fig9, "table2": _table2, "table3": _table3,
     "datasets": _datasets}[experiment](out, result, quick)


def _note(quick: bool, p=None) -> str:
    """What a title says of the run's profile: quick, and MAIGDT's options beyond the paper where they are on."""
    options = []
    if p is not None and p.history_weight:
        options.append(f"with the history term, W = {p.history_weight:g}")
    if p is not None and not p.action_tokens:
        options.append("without past actions in its history")
    note = f" (MAIGDT {' and '.join(options)}; not in the paper)" if options else ""
    if p is not None and p.shipped_sources:
        note += " (datasets from the shipped source policies where they exist)"
    if not quick:
        return note
    tiny = "tiny networks (the shipped sources full size)" if p is not None and p.shipped_sources else "tiny networks"
    return note + f" (quick profile: {tiny} and budgets, a smoke test, not a result)"


def _fig8(out: Path, result: dict, quick: bool) -> None:
    from fisher.experiments.stage1_outputs import curves
    from fisher.sim.record import atomic_write
    from fisher.sim.render import new_figure
    p = result["plan"]
    rows = [dict(experiment="fig8", algorithm=o.algorithm, dataset=o.data[0].kind, n_agents=o.n_agents,
                 seed=o.seed, step=r["step"], wall_s=r["wall_s"], normalised_reward=r["normalised_reward"],
                 eval_return=r["eval_return"]) for o in p.offline for r in result["offline"][o.name]]
    write_csv(rows, out / "fig8.csv")
    table = ["| N | dataset | algorithm | final normalised reward | best | std over evaluations (second half) "
             "| seeds |", "|---|---|---|---|---|---|---|"]
    for n in sorted({o.n_agents for o in p.offline}):
        for kind in ("expert", "sub-optimal"):
            for algo in ("maigdt", "cql"):
                runs = [o for o in p.offline if (o.n_agents, o.data[0].kind, o.algorithm) == (n, kind, algo)]
                if not runs:
                    continue
                logs = [[r["normalised_reward"] for r in result["offline"][o.name]] for o in runs]
                final, best = _mean_std(v[-1] for v in logs), _mean_std(max(v) for v in logs)
                swing = _mean_std(float(np.std(v[len(v) // 2:])) for v in logs)
                table.append(f"| {n} | {kind} | {ALGORITHM_LABELS[algo]} | {_fmt(*final)} | {_fmt(*best)} | "
                             f"{_fmt(*swing)} | {len(runs)} |")
    _write_text(out / "fig8.md", f"# Fig. 8: MAIGDT vs CQL, scenario 1{_note(quick, p)}\n\n" + "\n".join(table)
                + "\n\nNormalised reward (random 0, APF expert 1) of the deterministic policy; mean +- std over "
                  "training seeds.\n")
    steps = sorted({r["step"] for r in rows})
    grid = np.array(steps, float)
    panels = sorted({r["n_agents"] for r in rows})
    fig = new_figure(figsize=(4.4 * len(panels), 3.6))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    renamed = [dict(r, episode=r["step"]) for r in rows]
    groups = curves(renamed, ("n_agents", "algorithm", "dataset"), grid)
    for ax, n in zip(axes, panels):
        for (gn, algo, kind), y in sorted(groups.items()):
            if gn != n:
                continue
            mean, std = y.mean(axis=0), y.std(axis=0)
            line, = ax.plot(grid, mean, ls="-" if kind == "expert" else "--", color=ALGORITHM_COLOURS[algo],
                            label=f"{ALGORITHM_LABELS[algo]}, {kind} ({len(y)} seed{'s' if len(y) > 1 else ''})")
            ax.fill_between(grid, mean - std, mean + std, color=line.get_color(), alpha=0.15, lw=0)
        ax.axhline(1.0, color="0.4", ls=":", lw=1)
        ax.set_title(f"N = {n}")
        ax.set_xlabel("gradient steps")
        ax.set_ylabel("normalised reward (expert 1, random 0)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"fig8: MAIGDT vs CQL on the expert and sub-optimal datasets{_note(quick, p)}", y=1.04)
    with atomic_write(out / "fig8.png") as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")
    panels_t = []
    for n in panels:
        es = [e for e in p.evals if e.n_agents == n]
        panels_t.append((f"scenario 1, N = {n}", [_first_record(out, e.name) for e in es], [e.label for e in es]))
    _trajectory_figure(panels_t, out / "fig8_trajectories.png", f"fig8: first evaluation episode{_note(quick, p)}")


def _fig9(out: Path, result: dict, quick: bool) -> None:
    from fisher.data.dataset import load_dataset
    from fisher.eval.metrics import metrics
    from fisher.experiments.stage2 import _demo_file, winding_rad
    p, docs = result["plan"], result["evals"]
    rows, table = [], ["| N | task | demonstration E(min-d) /m | demonstration side | FISHER E(min-d) /m | "
                       "difference /m | same side (episodes) | FISHER danger time /s | FISHER full episodes | "
                       "APF E(min-d) /m |", "|---|---|---|---|---|---|---|---|---|---|"]
    panels = []
    for n in sorted({e.n_agents for e in p.evals}):
        for task in ("2-cw", "2-ccw"):
            demo = load_dataset(_demo_file(out, task, n)).episodes[0]
            d_side = np.sign(winding_rad(demo))
            d_min = metrics(demo)["min_distance_mean"]
            fisher = [docs[e.name] for e in p.evals if (e.n_agents, e.scenario, e.label) == (n, task, "FISHER")]
            apf = [docs[e.name] for e in p.evals if (e.n_agents, e.scenario, e.label) == (n, task, "APF")]
            if not fisher:  # not evaluated yet (a part of the grid is done)
                continue
            per_seed = [_mean_std(ep["min_distance_mean"] for ep in d["episodes"])[0] for d in fisher]
            same = [np.sign(ep["winding_rad"]) == d_side for d in fisher for ep in d["episodes"]]
            f_mean, f_std = _mean_std(per_seed)
            episodes = [ep for d in fisher for ep in d["episodes"]]
            danger = np.mean([ep["danger_time_s"] for ep in episodes])
            full = sum(ep["ending"] == "time_limit" for ep in episodes)
            a_mean, a_std = _mean_std(ep["min_distance_mean"] for d in apf for ep in d["episodes"])
            table.append(f"| {n} | {task} | {d_min:.2f} | {'CW' if d_side < 0 else 'CCW'} | {_fmt(f_mean, f_std)} "
                         f"| {abs(f_mean - d_min):.2f} | {sum(same)}/{len(same)} | {danger:.2f} | "
                         f"{full}/{len(episodes)} | {_fmt(a_mean, a_std)} |")
            for d in fisher + apf:
                for ep in d["episodes"]:
                    rows.append(dict(experiment="fig9", n_agents=n, task=task, controller=d["spec"]["label"],
                                     seed=d["spec"]["seed"], episode_seed=ep["seed"], ending=ep["ending"],
                                     winding_rad=ep["winding_rad"], demonstration_winding_rad=winding_rad(demo),
                                     demonstration_min_distance=d_min,
                                     **{k: ep[k] for k in METRIC_KEYS}))
            first = [e for e in p.evals if (e.n_agents, e.scenario, e.label) == (n, task, "FISHER")][0]
            panels.append((f"{task}, N = {n}", [demo, _first_record(out, first.name)],
                           ["demonstration (APF)", f"FISHER (seed {first.seed})"]))
    write_csv(rows, out / "fig9.csv")
    _write_text(out / "fig9.md", f"# Fig. 9: CW and CCW with one MAIGDT per N{_note(quick, p)}\n\n" + "\n".join(table)
                + "\n\nFISHER: mean +- std over training seeds (danger time: the mean over all its episodes; full: "
                  "episodes that ran to the time limit); side: the sign of the angle the team's centroid sweeps round "
                  "the obstacle (CW negative).\n")
    _trajectory_figure(panels, out / "fig9.png",
                       f"fig9: the model follows the demonstration it is given{_note(quick, p)}")


def _filter_note(p) -> str:
    """What the tables say of their "+ CBF filter" rows, where they have some."""
    if not any(e.safety_filter for e in p.evals):
        return ""
    return (" FISHER + CBF filter (not in the paper): the same models and demonstrations, their actions through the "
            "control-barrier-function safety filter of fisher.experts.safety, which keeps each AUV 8.5 m from every "
            "obstacle's surface and reads the true obstacle positions and current, as the experts do.")


def _dagger_note(p) -> str:
    """What the tables say of their "FISHER + DAgger (K = k)" rows, where they have some."""
    if not any(e.label.startswith("FISHER + DAgger") for e in p.evals):
        return ""
    from fisher.experiments.stage2 import (DAGGER_SEED, DAGGER_SEED_STRIDE, LABEL_SEPARATION_M, dagger_episodes,
                                           layout_episodes)
    c = p.chain
    n = dagger_episodes(p.quick)
    filtered = any(e.label.startswith("FISHER + DAgger") and e.safety_filter for e in p.evals)
    seeds = f"seeds {DAGGER_SEED} + {DAGGER_SEED_STRIDE} (k - 1) to {DAGGER_SEED} + {DAGGER_SEED_STRIDE} (k - 1) + "
    if c.scenarios or c.demos:
        counts = layout_episodes(p.quick, len(c.units("4")))
        where = (f"{sum(counts)} randomised layouts of scenario{'s' if len(c.layouts('4')) > 1 else ''} "
                 f"{', '.join(c.layouts('4'))}"
                 + (f", the driver reading the first APF demonstration of scenario{'s' if len(c.demos) > 1 else ''} "
                    f"{', '.join(c.demos)}, shared out over each scenario's layouts" if c.demos else "")
                 + f" ({', '.join(map(str, counts))} in that order, {seeds}{sum(counts) - 1}"
                 + ("; each conditioned on its scenario's first APF demonstration)" if not c.demos else ")"))
    else:
        where = f"{n} randomised scenario-4 layouts ({seeds}{n - 1})"
    return (f" FISHER + DAgger (K = {p.dagger}; not in the paper): each FISHER model after {p.dagger} DAgger "
            f"iteration{'s' if p.dagger > 1 else ''}. In iteration k the model of iteration k - 1 drives {where}, "
            "each visited state labelled with "
            + ("the same model's action" if c.labeller == "self" else
               f"the action of {c.labeller} (the APF's field computed on that state, flown through the LQR tracker)")
            + " through the CBF filter"
            + (f" (keeping the AUVs' look-ahead points {c.label_separation_m:g} m apart, not the filter's "
               f"{LABEL_SEPARATION_M:g} m)" if c.label_separation_m != LABEL_SEPARATION_M else "")
            + ", and "
            + (f"that model is fine-tuned for {c.steps} gradient steps (a fresh optimiser)" if c.steps
               else "MAIGDT is trained afresh")
            + ", with the same settings, on the expert datasets and all the relabelled episodes so far (their z from "
            "the demonstration the driver read"
            + (f"; a window whose label the filter changed is drawn {c.correction_weight:g} times as often as any "
               "other" if c.correction_weight != 1.0 else "")
            + "). The filter labels only while collecting: the FISHER + DAgger rows "
            "run the model alone"
            + (", the FISHER + DAgger + CBF filter rows through the filter." if filtered else "."))


def _table2(out: Path, result: dict, quick: bool) -> None:
    p, docs = result["plan"], result["evals"]
    rows = controller_rows([docs[e.name] for e in p.evals], ("condition", "n_agents", "label"))
    for r in rows:
        r["evaluated_in"] = r["condition"]
    if any(r["condition"] == "ekf" for r in rows):  # the experts' EKF rows: their nominal ones (true state)
        rows += [dict(r, condition="ekf") for r in rows if r["seeds"] == 0 and r["condition"] == "nominal"]
    write_csv([dict(r, experiment="table2", scenario="4") for r in rows], out / "table2.csv")
    parts = [f"# Table II: scenario 4{_note(quick, p)}\n"]
    titles = {"nominal": "Nominal", "ekf": "Target from the EKF (robustness, beyond the paper)",
              "current-2x": "Twice the default current (robustness, beyond the paper)"}
    for cond in [c for c in titles if any(r["condition"] == c for r in rows)]:
        sel = sorted((r for r in rows if r["condition"] == cond), key=lambda r: r["n_agents"])
        parts += [f"## {titles[cond]}\n", metrics_markdown(sel, ("n_agents", "label")), ""]
    parts.append("Learners: mean +- std over training seeds of each seed's episode mean (one seed: its mean "
                 "alone); experts: over episodes. "
                 "APF and MPC read the true world state, so the EKF condition changes only the learners' inputs: "
                 "the experts' rows there are their nominal ones. MPC runs with iteration limits only (no "
                 "real-time deadline), so its rows do not depend on the machine's load. FISHER's seeds are "
                 "MAIGDT's training seeds on datasets from one MADAC run (seed 0) per scenario; SAC+CTDE's are "
                 "whole online runs. The metrics are over the steps each episode ran: rows whose full "
                 "episodes are fewer than their episodes include episodes that ended early (collision or "
                 "target lost)." + _filter_note(p) + _dagger_note(p))
    _write_text(out / "table2.md", "\n".join(parts) + "\n")
    panels = []
    for n in sorted({e.n_agents for e in p.evals}):
        es = [e for e in p.evals if e.n_agents == n and e.condition == "nominal" and e.seed in (None, 0)
              and e.label != "SAC+CTDE (mixed)" and e.label != "SAC+CTDE (split)"]
        panels.append((f"scenario 4, N = {n}", [_first_record(out, e.name) for e in es], [e.label for e in es]))
    _trajectory_figure(panels, out / "table2.png", f"table2: first nominal evaluation episode{_note(quick, p)}")


def _table3(out: Path, result: dict, quick: bool) -> None:
    p, docs = result["plan"], result["evals"]
    sel = [docs[e.name] for e in p.evals]
    rows = controller_rows(sel, ("scenario", "n_agents", "label"))
    for r in rows:
        chosen = [ep.get("demonstration") for d in sel for ep in d["episodes"]
                  if (d["spec"]["scenario"], d["spec"]["n_agents"], d["spec"]["label"])
                  == (r["scenario"], r["n_agents"], r["label"]) and ep.get("demonstration")]
        r["demonstrations"] = "; ".join(f"{c} x{chosen.count(c)}" for c in sorted(set(chosen)))
    write_csv([dict(r, experiment="table3") for r in rows], out / "table3.csv")
    text = metrics_markdown(sorted(rows, key=lambda r: (r["scenario"], r["n_agents"])), ("scenario", "n_agents",
                                                                                         "label"))
    used = "\n".join(_chosen_lines(rows))
    _write_text(out / "table3.md", f"# Table III: generalisation to G1 and G2{_note(quick, p)}\n\n{text}\n\n"
                "FISHER conditioned per episode on the APF demonstration of scenarios 1-5 whose obstacle chart is "
                "nearest (fisher.learn.demo_choice); chosen demonstrations (scenario/seed x episodes):\n\n"
                f"{used}\n" + (f"\n{notes}\n" if (notes := (_filter_note(p) + _dagger_note(p)).strip()) else ""))
    panels = []
    for g in ("G1", "G2"):
        for n in sorted({e.n_agents for e in p.evals}):
            es = [e for e in p.evals if (e.scenario, e.n_agents) == (g, n) and e.seed in (None, 0)]
            panels.append((f"{g}, N = {n}", [_first_record(out, e.name) for e in es], [e.label for e in es]))
    _trajectory_figure(panels, out / "table3.png", f"table3: first evaluation episode (layouts vary){_note(quick, p)}")


def _chosen_lines(rows: list[dict]) -> list[str]:
    """The demonstrations chosen in each (map, N) cell, once per cell where its FISHER rows chose alike
    (the choice reads the layout, not the model: rows over the same seeds agree), else per row."""
    cells: dict[tuple, dict[str, list[str]]] = {}
    for r in rows:
        if r["demonstrations"]:
            cells.setdefault((r["scenario"], r["n_agents"]), {}).setdefault(r["demonstrations"], []).append(r["label"])
    lines = []
    for (g, n), by in sorted(cells.items()):
        if len(by) == 1:
            lines.append(f"- {g}, N = {n}: {next(iter(by))}")
        else:
            lines += [f"- {g}, N = {n} ({'; '.join(labels)}): {d}" for d, labels in by.items()]
    return lines


def _final(value: float) -> str:
    """A source's last training evaluation, or "-" where there is none to show: a shipped policy
    (its figures are in its README) or a source run whose log is not the finished run's."""
    return "-" if math.isnan(value) else f"{value:.2f}"


DATASET_KEYS = ("min_distance_mean", "consistency_mean", "danger_time_s")


def _datasets(out: Path, result: dict, quick: bool) -> None:
    from fisher.eval.metrics import metrics
    from fisher.experiments.reproduce import _configs
    from fisher.experiments.stage2 import DATASET_SEED, _source, finished_dataset
    from fisher.learn.train import finished_rows
    from fisher.sim.record import atomic_write
    from fisher.sim.render import new_figure
    p = result["plan"]
    rows = []
    for d in p.datasets:
        ds = finished_dataset(out, d, p)
        if ds is None:  # not (fully) collected yet
            continue
        path = out / "datasets" / f"{d.name}.npz"
        episodes = ds.episodes
        per_episode = [metrics(rec) for rec in episodes]
        shipped = p.shipped(d)
        if shipped is None:
            spec = _source(d, quick, p.bc_weight)
            source, log = spec.name, finished_rows(out / "runs" / spec.name, *_configs(spec))
        else:  # its training figures are in the shipped policies' README
            source, log = "shipped " + p.expert_label(d).split(":shipped:")[1], None
        row = dict(experiment="datasets", kind=d.kind, scenario=d.scenario, n_agents=d.n_agents, file=path.name,
                   source=source, source_final_normalised_reward=log[-1]["normalised_reward"] if log else math.nan,
                   episodes=len(episodes), full=sum(r.termination_reason == "time_limit" for r in episodes),
                   steps=sum(r.n_steps for r in episodes))
        for key in DATASET_KEYS:
            row[key], row[key + "_sd"] = _mean_std(m[key] for m in per_episode)
        rows.append(row)
    if not rows:
        return
    write_csv(rows, out / "datasets.csv")
    head = ["N", "dataset", "scenario", "source run", "source's last training evaluation", "full episodes",
            "steps"] + [METRIC_HEADERS[k] for k in DATASET_KEYS]
    table = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(rows, key=lambda r: (r["n_agents"], r["kind"], r["scenario"])):
        table.append(f"| {r['n_agents']} | {r['kind']} | {r['scenario']} | `{r['source']}` | "
                     f"{_final(r['source_final_normalised_reward'])} | {r['full']}/{r['episodes']} | {r['steps']} | "
                     + " | ".join(_fmt(r[k], r[k + '_sd']) for k in DATASET_KEYS) + " |")
    _write_text(out / "datasets.md", f"# Stage 2's datasets{_note(quick, p)}\n\n" + "\n".join(table)
                + "\n\nEach dataset: episodes of its source policy with deterministic actions on randomised layouts "
                  f"(seeds from {DATASET_SEED}), recorded as they ran (an episode that ended early stays in). "
                  "Metrics: mean +- std over the episodes, each over the steps it ran. Expert: MADAC on the APF "
                  "demonstrations; sub-optimal: SAC+CTDE on the cooperative reward.\n")
    ns = sorted({r["n_agents"] for r in rows})
    fig = new_figure(figsize=(4.6 * len(ns), 3.6))
    axes = fig.subplots(1, len(ns), squeeze=False)[0]
    for ax, n in zip(axes, ns):
        scen = sorted({r["scenario"] for r in rows if r["n_agents"] == n})
        for j, kind in enumerate(("expert", "sub-optimal")):
            sel = {r["scenario"]: r for r in rows if (r["n_agents"], r["kind"]) == (n, kind)}
            x = [i + (j - 0.5) * 0.38 for i, s in enumerate(scen) if s in sel]
            got = [sel[s] for s in scen if s in sel]
            if not got:
                continue
            ax.bar(x, [r["min_distance_mean"] for r in got], 0.36, yerr=[r["min_distance_mean_sd"] for r in got],
                   color="C0" if kind == "expert" else "C1", alpha=0.8, capsize=2, label=kind)
            for xi, r in zip(x, got):
                ax.annotate(f"{r['full']}/{r['episodes']}", (xi, 0.3), ha="center", fontsize=6, color="white")
        ax.set_xticks(range(len(scen)), [f"scenario {s}" for s in scen], fontsize=7)
        ax.set_ylabel("E(min-distance) /m (bars: full / all episodes)")
        ax.set_title(f"N = {n}")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Stage 2's datasets{_note(quick, p)}", y=1.04)
    with atomic_write(out / "datasets.png") as f:
        fig.savefig(f, format="png", dpi=120, bbox_inches="tight")
