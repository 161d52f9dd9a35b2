"""Diagnosis: how FISHER (a table2 MAIGDT run) depends on its conditioning demonstration, on held-out layouts."""
import sys
import numpy as np, torch
torch.set_num_threads(1)
from fisher.data.dataset import load_dataset, record_dataset
from fisher.data.rollout import rollout
from fisher.learn.maigdt import load_maigdt, MAIGDTPolicy
from fisher.learn.demo_choice import DemonstrationChoicePolicy
from fisher.learn.evaluate import record_return
from fisher.sim.env import make_env
from fisher.policies import make_policy

run, n = sys.argv[1], int(sys.argv[2])
seeds = [int(s) for s in sys.argv[3].split(",")]
T2 = "runs/table2"
model, demo0 = load_maigdt(f"{run}/policy.safetensors")
env = make_env("4", n, sim="sim2", randomize=True)
apf_demos = load_dataset(f"{T2}/demos/demos_4_n{n}_apf_10.npz").episodes
madac_eps = load_dataset(f"{T2}/datasets/expert_s4_n{n}.npz").episodes
apf = make_policy("apf")
for s in seeds:
    row = []
    def go(pol, label):
        rec = rollout(env, pol, seed=s)
        row.append(f"{label}: {rec.n_steps}/{env.max_steps} {rec.termination_reason[:6]} {record_return(rec, env.max_steps):8.0f}")
    go(MAIGDTPolicy(model, demo0), "apf-demo0")
    go(DemonstrationChoicePolicy(model, apf_demos), "apf-nearest")
    go(MAIGDTPolicy(model, madac_eps[0].extras["observations"]), "madac-ep0")
    same = record_dataset(env, apf, [s], scenario="4", expert="apf", randomize=True).episodes[0]
    go(MAIGDTPolicy(model, same.extras["observations"]), "apf-SAME")
    print(s, " | ".join(row), flush=True)
