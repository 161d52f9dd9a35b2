"""Table II at N = 3, K = 3 (apf-feedback), nominal, over training seeds 0, 1 and 2.

Seeds 0 and 1 from their evaluation files (k3/evals/, copied from runs/table2s/evals); seed 2 from its
table (its models and evaluation files were lost with runs/, so its row is read from
results/table2_apffb_n3_n4_seed2/k3/table2.md).  Mean and population std over the seeds' episode
means, as fisher's tables pool seeds; APF from its evaluation file beside them.  Run from the
repository root: ``python results/table2_apffb_n3_seeds01/pool_three_seeds.py``.
"""
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
N = 3
ROW = f"| {N} | FISHER + DAgger (K = 3, fine-tuned 3000 steps, labelled by apf-feedback) |"


def episodes(name: str) -> list[dict]:
    return json.loads((HERE / "k3" / "evals" / name).read_text())["episodes"]


def summary(eps: list[dict]) -> tuple[float, float, float, int, int]:
    return (np.mean([e["min_distance_mean"] for e in eps]), np.mean([e["consistency_mean"] for e in eps]),
            np.mean([e["danger_time_s"] for e in eps]), sum(e["ending"] == "time_limit" for e in eps), len(eps))


def from_evals(seed: int, cbf: bool = False) -> tuple[float, float, float, int, int]:
    return summary(episodes(f"maigdt_expert_s1+2+3+4+5_on4_n{N}_seed{seed}_hw1_noact_dagger3ft3000apffb_s4_n{N}_"
                            f"nominal_demo-4{'_cbf' if cbf else ''}_5ep.json"))


def from_table(path: Path, cbf: bool = False) -> tuple[float, float, float, int, int]:
    text = path.read_text().split("## Target from the EKF")[0]  # the nominal section
    row = ROW[:-2] + " + CBF filter |" if cbf else ROW
    cells = [c.strip() for c in next(ln for ln in text.splitlines() if ln.startswith(row))[len(row):].split("|")]
    full, n = map(int, cells[6].split("/"))
    return float(cells[0]), float(cells[2]), float(cells[5]), full, n


apf = summary(episodes(f"apf_s4_n{N}_nominal_5ep.json"))
print(f"APF: E(min-d) {apf[0]:.2f} m, consistency {apf[1]:.2f}, danger {apf[2]:.2f} s, {apf[3]}/{apf[4]} full")
for cbf in (False, True):
    seeds = {0: from_evals(0, cbf), 1: from_evals(1, cbf),
             2: from_table(HERE.parent / "table2_apffb_n3_n4_seed2" / "k3" / "table2.md", cbf)}
    print("through the CBF filter" if cbf else "model alone")
    for s, (d, c, danger, full, n) in seeds.items():
        print(f"  seed {s}: E(min-d) {d:.2f} m, consistency {c:.2f}, danger {danger:.2f} s, {full}/{n} full")
    v = np.array([x[:3] for x in seeds.values()])
    mean, std = v.mean(axis=0), v.std(axis=0)
    print(f"  seeds 0-2: E(min-d) {mean[0]:.2f} +- {std[0]:.2f} m ({mean[0] - apf[0]:+.2f} m from APF), consistency "
          f"{mean[1]:.2f} +- {std[1]:.2f} ({100 * (mean[1] / apf[1] - 1):+.1f} %), danger {mean[2]:.2f} +- "
          f"{std[2]:.2f} s, {sum(x[3] for x in seeds.values())}/{sum(x[4] for x in seeds.values())} full")
