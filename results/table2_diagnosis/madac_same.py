"""Diagnosis: FISHER conditioned on the scenario-4 MADAC source's own trajectory of the evaluated layout
(the training distribution of z; not allowed in the table, where the demonstration is the sim2sim expert's)."""
import sys
import numpy as np, torch
torch.set_num_threads(1)
from fisher.data.dataset import record_dataset
from fisher.data.rollout import rollout
from fisher.learn.maigdt import load_maigdt, MAIGDTPolicy
from fisher.learn.evaluate import record_return
from fisher.policies import make_policy
from fisher.sim.env import make_env
run, n = sys.argv[1], int(sys.argv[2])
seeds = [int(s) for s in sys.argv[3].split(",")]
model, demo = load_maigdt(f"{run}/policy.safetensors")
env = make_env("4", n, sim="sim2", randomize=True)
src = make_policy(f"madac:runs/table2/runs/madac_s4_n{n}_seed0_bcw0.4")
for s in seeds:
    same = record_dataset(env, src, [s], scenario="4", expert="madac", randomize=True, progress=False).episodes[0]
    rec = rollout(env, MAIGDTPolicy(model, same.extras["observations"]), seed=s)
    print(s, f"MADAC itself {same.n_steps} {same.termination_reason} {record_return(same, env.max_steps):.0f} | "
          f"FISHER on it {rec.n_steps}/{env.max_steps} {rec.termination_reason} {record_return(rec, env.max_steps):.0f}", flush=True)
