"""Run: python mismatch.py 2 5 (from the repository, with runs/table2s holding the run).
Scenario 4, N = 4, the K = 3 chain model of seed 0 conditioned on another scenario's APF demonstration."""
import sys
from pathlib import Path
from fisher.experiments.stage2 import EvalSpec, _evaluate
out = Path("/work/main/runs/table2s")
run = "maigdt_expert_s1+2+3+4+5_on4_n4_seed0_hw1_noact_dagger3ft3000apffb"
for demo in sys.argv[1:]:
    spec = EvalSpec(f"demo {demo}", f"offline:{run}", "4", 4, "nominal", 0, demo=demo, episodes=5)
    doc = _evaluate(spec, out, Path(__file__).parent / f"demo{demo}.json")
    for e in doc["episodes"]:
        print(demo, e["seed"], round(e["min_distance_mean"], 2), round(e["danger_time_s"], 2),
              round(e["min_obstacle_distance"], 2), e["ending"], flush=True)
