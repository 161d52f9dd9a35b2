"""Diagnosis: does the conditioning demonstration decide FISHER's danger time in Table II?

    python results/table2_diagnosis/demo_choice_danger.py RUN N SEEDS [FOLDER]

RUN: a table2 MAIGDT run folder; N: its AUVs; SEEDS: comma-separated evaluation seeds (Table II's are 400000-);
FOLDER: the experiment folder with demos/demos_4_nN_apf_10.npz (default runs/table2s).  Per layout, the six
metrics' danger time, min obstacle distance and E(min-distance) for three conditionings: the first APF
demonstration (what Table II uses), the APF demonstration nearest the layout (the table3 rule over the 10
scenario-4 demonstrations), and APF's own run of the same layout (an oracle, not allowed at evaluation: SPEC
wants a demonstration that is not a trajectory of the evaluated episode).  One JSON line per (layout, conditioning).
"""
import json
import sys

import torch

from fisher.data.dataset import load_dataset, record_dataset
from fisher.data.rollout import rollout
from fisher.eval.metrics import metrics
from fisher.learn.demo_choice import DemonstrationChoicePolicy
from fisher.learn.maigdt import MAIGDTPolicy, load_maigdt
from fisher.policies import make_policy
from fisher.sim.env import make_env

torch.set_num_threads(1)
run, n = sys.argv[1], int(sys.argv[2])
seeds = [int(s) for s in sys.argv[3].split(",")]
folder = sys.argv[4] if len(sys.argv) > 4 else "runs/table2s"
model, _ = load_maigdt(f"{run}/policy.safetensors")
env = make_env("4", n, sim="sim2", randomize=True)
demos = load_dataset(f"{folder}/demos/demos_4_n{n}_apf_10.npz").episodes
apf = make_policy("apf")
for s in seeds:
    same = record_dataset(env, apf, [s], scenario="4", expert="apf", randomize=True).episodes[0]
    choice = DemonstrationChoicePolicy(model, demos)
    for label, pol in (("first", MAIGDTPolicy(model, demos[0].extras["observations"])), ("nearest", choice),
                       ("same-layout", MAIGDTPolicy(model, same.extras["observations"]))):
        rec = rollout(env, pol, seed=s)
        m = metrics(rec)
        print(json.dumps({"seed": s, "demo": label, "chosen": choice.chosen if label == "nearest" else None,
                          "steps": rec.n_steps, "ending": rec.termination_reason,
                          "danger_s": round(m["danger_time_s"], 2),
                          "min_obstacle_m": round(m["min_obstacle_distance"], 2),
                          "min_distance_mean_m": round(m["min_distance_mean"], 2)}), flush=True)
