"""Table II diagnosis: MAIGDT on scenario 4's dataset alone with a policy that sees z and the current
state only (no past states, no past actions; W = 0 as there are no earlier positions), in training and
at execution.  Everything else as runs/diag_maigdt_s4only_hw1 (seed 0, its reference).

python runs/memoryless_exp.py STEPS OUT"""
import sys
from pathlib import Path

import torch
from torch.nn import functional as F

from fisher.learn.evaluate import NormalisedReward
from fisher.learn.maigdt import MAIGDT, MAIGDTConfig, MAIGDTOfflineConfig
from fisher.learn.offline import OfflineConfig, resume_info, train_offline

steps, out = int(sys.argv[1]), Path(sys.argv[2])
_policy = MAIGDT.policy


def policy(self, z, states, actions, agent, last_only=False):
    if not last_only:
        raise RuntimeError("memoryless variant: training goes through loss_terms below")
    return _policy(self, z, states[:, -1:], torch.zeros_like(actions[:, -1:]), agent, True)


def loss_terms(self, batch):
    B = len(batch["length"])
    rows, cur = torch.arange(B), batch["length"] - 1
    z = self.encode(batch["hindsight"], batch["hindsight_mask"], batch["agent"])
    s = batch["states"][rows, cur][:, None]
    pred = self.normalise_action(_policy(self, z, s, torch.zeros(B, 1, 2), batch["agent"]))[:, 0]
    mse = F.mse_loss(pred, self.normalise_action(batch["actions"][rows, cur]))
    return {"loss": mse, "action_mse": mse}


MAIGDT.policy, MAIGDT.loss_terms = policy, loss_terms
if (out / "checkpoint.safetensors").exists():
    train_offline(None, None, None, out, resume=True, progress=False)
else:
    base = resume_info("runs/diag_maigdt_s4only_hw1")
    learner = MAIGDTOfflineConfig(MAIGDTConfig(), demo="runs/table2/demos/demos_4_n2_apf_10.npz")
    cfg = OfflineConfig(scenario="4", n_agents=2, steps=steps, seed=0, eval_every=1000, eval_episodes=5,
                        eval_seed=100000, checkpoint_every=1000, randomize=True, torch_threads=1)
    train_offline(learner, cfg, "runs/table2/datasets/expert_s4_n2.npz", out,
                  reference=NormalisedReward(**base["reference"]), progress=False)
