"""Pool the rows of table2.csv or table3.csv files of disjoint training seeds into one table.

Usage: python tools/pool_seeds.py table2|table3 OUT_DIR A.csv B.csv [...]

For tables measured in experiment folders that no longer exist together (a session's run folders
lost, say): each learner row is pooled over the files' seeds exactly as one table of all seeds
would give it (fisher.experiments.stage2_outputs.pool_rows); the experts' rows must agree, and
tables whose rows name their training seeds must not share one.
Writes OUT_DIR/NAME.csv and OUT_DIR/NAME.md (the tables' layout, no notes or figures).
"""
import csv
import sys
from pathlib import Path

from fisher.experiments.stage2_outputs import metrics_markdown, pool_rows, write_csv

INTS = ("n_agents", "seeds", "episodes", "full")
TEXT = ("condition", "label", "training_seeds", "evaluated_in", "experiment", "scenario", "demonstrations")


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [{k: (v if k in TEXT else int(v) if k in INTS else float(v)) for k, v in r.items()} for r in rows]


def main(argv):
    if len(argv) < 4 or argv[0] not in ("table2", "table3"):
        sys.exit(__doc__)
    name, out, files = argv[0], Path(argv[1]), argv[2:]
    keys = ("condition", "n_agents", "label") if name == "table2" else ("scenario", "n_agents", "label")
    rows = pool_rows([read(f) for f in files], keys)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / f"{name}.csv")
    groups = sorted({r[keys[0]] for r in rows}, key=lambda g: ["nominal", "ekf", "current-2x", "G1", "G2"].index(g))
    parts = [f"# {name}: learner rows pooled over the training seeds of {', '.join(files)}\n"]
    for g in groups:
        sel = sorted((r for r in rows if r[keys[0]] == g), key=lambda r: r["n_agents"])
        parts += [f"## {g}\n", metrics_markdown(sel, ("n_agents", "label")), ""]
    (out / f"{name}.md").write_text("\n".join(parts))
    print((out / f"{name}.md").read_text())


if __name__ == "__main__":
    main(sys.argv[1:])
