"""Diagnosis: FISHER with z held constant (its mean over the demonstration) against the time-indexed z."""
import sys
import numpy as np, torch
torch.set_num_threads(1)
from fisher.data.rollout import rollout
from fisher.learn.maigdt import load_maigdt, MAIGDTPolicy
from fisher.learn.evaluate import record_return
from fisher.sim.env import make_env
run, n, scen = sys.argv[1], int(sys.argv[2]), sys.argv[3]
seeds = [int(s) for s in sys.argv[4].split(",")]
model, demo = load_maigdt(f"{run}/policy.safetensors")
env = make_env(scen, n, sim="sim2", randomize=True)
for s in seeds:
    row = []
    for label in ("time-indexed z", "mean z", "z of step 0"):
        pol = MAIGDTPolicy(model, demo)
        if label == "mean z":
            pol._z = pol._z.mean(dim=0, keepdim=True).expand_as(pol._z).clone()
        elif label == "z of step 0":
            pol._z = pol._z[:1].expand_as(pol._z).clone()
        rec = rollout(env, pol, seed=s)
        row.append(f"{label}: {rec.n_steps}/{env.max_steps} {rec.termination_reason[:6]} {record_return(rec, env.max_steps):8.0f}")
    print(s, " | ".join(row), flush=True)
