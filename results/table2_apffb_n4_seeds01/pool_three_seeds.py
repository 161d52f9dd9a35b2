"""Table II at N = 4, K = 3 (apf-feedback), nominal, over training seeds 0, 1 and 2.

Seeds 0 and 1 from their evaluation files (k3/evals/); seed 2 from its table (its models and
evaluation files were lost with runs/, so its row is read from
results/table2_apffb_n3_n4_seed2/k3/table2.md).  Mean and population std over the seeds' episode
means, as fisher's tables pool seeds.  Run from the repository root:
``python results/table2_apffb_n4_seeds01/pool_three_seeds.py``.
"""
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
ROW = "| 4 | FISHER + DAgger (K = 3, fine-tuned 3000 steps, labelled by apf-feedback) |"
APF = (12.122, 197.461)  # APF's nominal row of k3/table2.csv


def from_evals(seed: int) -> tuple[float, float, float, int, int]:
    name = f"maigdt_expert_s1+2+3+4+5_on4_n4_seed{seed}_hw1_noact_dagger3ft3000apffb_s4_n4_nominal_demo-4_5ep.json"
    eps = json.loads((HERE / "k3" / "evals" / name).read_text())["episodes"]
    return (np.mean([e["min_distance_mean"] for e in eps]), np.mean([e["consistency_mean"] for e in eps]),
            np.mean([e["danger_time_s"] for e in eps]), sum(e["ending"] == "time_limit" for e in eps), len(eps))


def from_table(path: Path) -> tuple[float, float, float, int, int]:
    text = path.read_text().split("## Target from the EKF")[0]  # the nominal section
    cells = [c.strip() for c in next(ln for ln in text.splitlines() if ln.startswith(ROW))[len(ROW):].split("|")]
    full, episodes = map(int, cells[6].split("/"))
    return float(cells[0]), float(cells[2]), float(cells[5]), full, episodes


seeds = {0: from_evals(0), 1: from_evals(1),
         2: from_table(HERE.parent / "table2_apffb_n3_n4_seed2" / "k3" / "table2.md")}
for s, (d, c, danger, full, n) in seeds.items():
    print(f"seed {s}: E(min-d) {d:.2f} m, consistency {c:.2f}, danger {danger:.2f} s, {full}/{n} full")
v = np.array([x[:3] for x in seeds.values()])
mean, std = v.mean(axis=0), v.std(axis=0)
print(f"seeds 0-2: E(min-d) {mean[0]:.2f} +- {std[0]:.2f} m ({mean[0] - APF[0]:+.2f} m from APF), consistency "
      f"{mean[1]:.2f} +- {std[1]:.2f} ({100 * (mean[1] / APF[1] - 1):+.1f} %), danger {mean[2]:.2f} +- {std[2]:.2f} s, "
      f"{sum(x[3] for x in seeds.values())}/{sum(x[4] for x in seeds.values())} full")
