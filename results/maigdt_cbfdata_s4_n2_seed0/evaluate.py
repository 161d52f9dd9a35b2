"""Six metrics of the filtered-data MAIGDT on Table II's nominal layouts (scenario 4, N = 2, seeds 400000-400004),
alone and through the CBF filter, as fisher.experiments.stage2 evaluates FISHER (randomised layouts, sim2).

Run from the repository root: python results/maigdt_cbfdata_s4_n2_seed0/evaluate.py [RUN]
"""
import json
import sys
from pathlib import Path

from fisher.data.rollout import rollout
from fisher.eval.metrics import metrics
from fisher.experiments.stage2 import winding_rad
from fisher.policies import make_policy, one_inference_thread
from fisher.sim.env import make_env

run = sys.argv[1] if len(sys.argv) > 1 else "runs/maigdt_cbfdata_s4_n2_seed0"
one_inference_thread()
env = make_env("4", 2, sim="sim2", randomize=True)
doc = {}
for label, spec in (("alone", f"maigdt:{run}"), ("cbf", f"cbf:maigdt:{run}")):
    policy = make_policy(spec)
    rows = []
    for k in range(5):
        rec = rollout(env, policy, seed=400_000 + k)
        rows.append(dict(metrics(rec), seed=400_000 + k, steps=rec.n_steps, ending=rec.termination_reason,
                         winding_rad=winding_rad(rec)))
        print(label, rows[-1]["seed"], rows[-1]["ending"], round(rows[-1]["min_distance_mean"], 2),
              round(rows[-1]["danger_time_s"], 2), flush=True)
    doc[label] = rows
Path(__file__).with_name("episodes.json").write_text(json.dumps(doc, indent=1) + "\n")
