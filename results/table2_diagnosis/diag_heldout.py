"""Table II diagnosis: one variant's policy on held-out scenario-4 layouts (N = 2, seeds 200000..200009),
normalised by the random policy and APF on the same seeds.

python runs/diag_heldout.py VARIANT RUN_FOLDER   (VARIANT: paper, noact, memoryless, bc)"""
import json
import sys

import numpy as np
import torch

torch.set_num_threads(1)
from fisher.learn.evaluate import NormalisedReward, episode_outcomes, random_returns  # noqa: E402
from fisher.policies import make_policy  # noqa: E402
from fisher.sim.env import make_env  # noqa: E402

variant, run = sys.argv[1], sys.argv[2]
seeds = list(range(200000, 200010))
env = make_env("4", 2, sim="sim2", randomize=True)
if variant in ("noact", "memoryless"):  # the diagnosis runs' patches (training and execution alike)
    sys.argv = [sys.argv[0], "0", "/nonexistent"]
    exec(open(f"runs/{'noact_exp' if variant == 'noact' else 'memoryless_exp'}.py").read().split("if (out /")[0]
         .split("if len(sys.argv) > 3")[0])
if variant == "bc":
    sys.argv = [sys.argv[0], "2", "4", "4000", "0"]
    src = open("results/table2_diagnosis/bc.py").read().split("env = make_env")[0]
    exec(src)
    policy = BC()  # noqa: F821
    seeds = list(range(200000, 200010))  # bc.py's code set its own
else:
    from fisher.learn.maigdt import load_maigdt_policy
    policy = load_maigdt_policy(f"{run}/policy.safetensors")
rand = random_returns(env.scenario, 2, env.config, seeds)
expert = episode_outcomes(make_policy("apf"), env.scenario, 2, env.config, seeds)
ref = NormalisedReward(float(rand.mean()), float(np.mean([o["return"] for o in expert])))
outs = episode_outcomes(policy, env.scenario, 2, env.config, seeds)
ends = [o["reason"] for o in outs]
print(json.dumps({"variant": variant, "run": run, "normalised_reward": ref([o["return"] for o in outs]),
                  "full": ends.count("time_limit"), "collision": ends.count("collision"),
                  "target_lost": ends.count("target_lost"), "steps": [o["steps"] for o in outs]}), flush=True)
