"""Table II diagnosis: MAIGDT on scenario 4's dataset alone with the action tokens of the policy's history
blanked (zeros, in training and at execution): a policy of z and the last K states only.  Everything else
as runs/diag_maigdt_s4only_hw1 (W = 1, seed 0, its reference).  With P > 0 also the foreign z of
runs/foreign_z_exp.py.

python runs/noact_exp.py STEPS OUT [P]"""
import sys
from pathlib import Path

import torch

from fisher.learn.evaluate import NormalisedReward
from fisher.learn.maigdt import MAIGDT, MAIGDTConfig, MAIGDTOfflineConfig
from fisher.learn.offline import OfflineConfig, resume_info, train_offline

steps, out = int(sys.argv[1]), Path(sys.argv[2])
_policy = MAIGDT.policy


def policy(self, z, states, actions, agent, last_only=False):
    # zeros in the env's units; what matters is that no past action reaches the model
    return _policy(self, z, states, torch.zeros_like(actions), agent, last_only)


MAIGDT.policy = policy
if len(sys.argv) > 3 and float(sys.argv[3]) > 0:
    sys.argv = [sys.argv[0], sys.argv[3], str(steps), str(out)]
    exec(open("runs/foreign_z_exp.py").read())
    raise SystemExit
if (out / "checkpoint.safetensors").exists():
    train_offline(None, None, None, out, resume=True, progress=False)
else:
    base = resume_info("runs/diag_maigdt_s4only_hw1")
    learner = MAIGDTOfflineConfig(MAIGDTConfig(history_weight=1.0), demo="runs/table2/demos/demos_4_n2_apf_10.npz")
    cfg = OfflineConfig(scenario="4", n_agents=2, steps=steps, seed=0, eval_every=1000, eval_episodes=5,
                        eval_seed=100000, checkpoint_every=1000, randomize=True, torch_threads=1)
    train_offline(learner, cfg, "runs/table2/datasets/expert_s4_n2.npz", out,
                  reference=NormalisedReward(**base["reference"]), progress=False)
