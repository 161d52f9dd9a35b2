"""Table II diagnosis 2: does FISHER inherit the MADAC source's danger time?  The scenario-4 expert dataset
(MADAC, N = 2) enters the 8 m danger zone in 18 of 20 episodes.  Record the source on seeds 300000.. and keep
the first 20 clean episodes (ran to the time limit, danger time 0); train MAIGDT without action tokens (W = 1,
4000 steps, seed 0, everything else as runs/diag_maigdt_s4only_hw1_noactopt) on them; score both on the
held-out layouts 200000..200009 with the six metrics.

python runs/curated_exp.py record|train|score"""
import json
import sys
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)
from fisher.data.dataset import load_dataset, make_dataset, save_dataset  # noqa: E402
from fisher.data.rollout import rollout  # noqa: E402
from fisher.eval.metrics import metrics  # noqa: E402
from fisher.sim.env import make_env  # noqa: E402

SRC = "runs/table2/runs/madac_s4_n2_seed0_bcw0.4"
DATA = Path("runs/curated/expert_s4_n2_clean.npz")
RUN = Path("runs/diag_maigdt_s4only_hw1_noact_clean")
BASE = Path("runs/diag_maigdt_s4only_hw1_noactopt")
what = sys.argv[1]
env = make_env("4", 2, sim="sim2", randomize=True)

if what == "record":
    from fisher.learn.policy import load_policy
    policy = load_policy(SRC, name=f"madac:{SRC}")
    kept, tried = [], 0
    for seed in range(300000, 300300):
        rec = rollout(env, policy, seed=seed, record_observations=True)
        tried += 1
        m = metrics(rec)
        if rec.termination_reason == "time_limit" and m["danger_time_s"] == 0.0:
            kept.append(rec)
        print(json.dumps({"seed": seed, "reason": rec.termination_reason, "danger_time_s": m["danger_time_s"],
                          "kept": len(kept)}), flush=True)
        if len(kept) == 20:
            break
    save_dataset(make_dataset(kept, scenario="4", expert=f"madac:{Path(SRC).name}", randomize=True), DATA)
    print(json.dumps({"tried": tried, "kept": len(kept)}))
elif what == "train":
    from fisher.learn.evaluate import NormalisedReward
    from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
    from fisher.learn.offline import OfflineConfig, resume_info, train_offline
    if (RUN / "checkpoint.safetensors").exists():
        train_offline(None, None, None, RUN, resume=True, progress=False)
    else:
        base = resume_info(str(BASE))
        learner = MAIGDTOfflineConfig(MAIGDTConfig(history_weight=1.0, action_tokens=False),
                                      demo="runs/table2/demos/demos_4_n2_apf_10.npz")
        cfg = OfflineConfig(scenario="4", n_agents=2, steps=4000, seed=0, eval_every=1000, eval_episodes=5,
                            eval_seed=100000, checkpoint_every=1000, randomize=True, torch_threads=1)
        train_offline(learner, cfg, str(DATA), RUN, reference=NormalisedReward(**base["reference"]), progress=False)
elif what == "score":
    from fisher.learn.evaluate import NormalisedReward, random_returns, record_return
    from fisher.learn.maigdt import load_maigdt_policy
    from fisher.policies import make_policy
    seeds = list(range(200000, 200010))
    rand = random_returns(env.scenario, 2, env.config, seeds)
    runs = [("apf", None)] + [(str(r), r) for r in sys.argv[2:]]
    ref = None
    for label, run in runs:
        policy = make_policy("apf") if run is None else load_maigdt_policy(f"{run}/policy.safetensors")
        recs = [rollout(env, policy, seed=s) for s in seeds]
        rets = [record_return(r, env.max_steps) for r in recs]
        if ref is None:
            ref = NormalisedReward(float(rand.mean()), float(np.mean(rets)))
        ms = [metrics(r) for r in recs]
        ends = [r.termination_reason for r in recs]
        print(json.dumps({"run": label, "normalised_reward": ref(rets), "full": ends.count("time_limit"),
                          "collision": ends.count("collision"), "target_lost": ends.count("target_lost"),
                          "danger_time_s": [round(m["danger_time_s"], 1) for m in ms],
                          "min_distance_mean": [round(m["min_distance_mean"], 2) for m in ms],
                          "min_obstacle_distance": [round(m["min_obstacle_distance"], 2) for m in ms]}), flush=True)
