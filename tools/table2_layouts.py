"""Six metrics of a MAIGDT run on Table II's layouts (scenario 4, seeds 400000-400004, randomised as
fisher.experiments.stage2 evaluates FISHER, sim2), alone and through the CBF filter, one row per episode.

Run from the repository root: python tools/table2_layouts.py RUN OUT.json [--agents N]
The run is conditioned on its own demonstration (the one its config names).
"""
import argparse
import json
from pathlib import Path

from fisher.data.rollout import rollout
from fisher.experiments.stage2 import EVAL_SEED, condition_overrides, episode_row
from fisher.policies import make_policy, one_inference_thread
from fisher.sim.env import make_env

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("run", help="a MAIGDT run folder")
parser.add_argument("out", help="the JSON file to write (per-episode metrics under 'alone' and 'cbf')")
parser.add_argument("--agents", type=int, default=2)
parser.add_argument("--episodes", type=int, default=5)
args = parser.parse_args()
if not Path(args.run).is_dir():
    parser.error(f"run {args.run!r}: not a folder")
one_inference_thread()
env = make_env("4", args.agents, sim="sim2", **condition_overrides("nominal"))
doc = {}
for label, spec in (("alone", f"maigdt:{args.run}"), ("cbf", f"cbf:maigdt:{args.run}")):
    policy = make_policy(spec)
    rows = []
    for k in range(args.episodes):
        rec = rollout(env, policy, seed=EVAL_SEED + k)
        rows.append(episode_row(rec, EVAL_SEED + k))
        print(label, rows[-1]["seed"], rows[-1]["ending"], round(rows[-1]["min_distance_mean"], 2),
              round(rows[-1]["danger_time_s"], 2), flush=True)
    doc[label] = rows
tmp = Path(args.out).with_suffix(".json.tmp")
tmp.write_text(json.dumps(doc, indent=1) + "\n")
tmp.replace(args.out)
