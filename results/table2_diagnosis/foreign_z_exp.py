"""Table II diagnosis: MAIGDT on scenario 4's dataset alone where, with probability P, a training
window's hindsight z comes from another episode of the same dataset (same AUV, same step t; clamped
to that episode's length), as the one-shot demonstration's z does at execution.  Everything else as
runs/diag_maigdt_s4only_hw1 (W = 1, seed 0, its reference).

python runs/foreign_z_exp.py P STEPS OUT"""
import sys
from pathlib import Path

import numpy as np

from fisher.learn import maigdt as maigdt_module
from fisher.learn.buffers import TrajectoryWindows, hindsight_window
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
from fisher.learn.offline import OfflineConfig, resume_info, train_offline

p, steps, out = float(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])


class ForeignHindsight(TrajectoryWindows):
    def sample(self, batch_size, device="cpu"):
        batch = super().sample(batch_size, device)
        swap = np.flatnonzero(self.rng.random(batch_size) < p)
        for b in swap:
            e, t, i = int(batch["episode"][b]), int(batch["t"][b]), int(batch["agent"][b])
            other = int(self.rng.integers(0, len(self.steps) - 1))
            other += other >= e  # any episode but e
            hs, hm = hindsight_window(self.observations[other][:, i], min(t, int(self.steps[other]) - 1), self.context)
            batch["hindsight"][b], batch["hindsight_mask"][b] = map(lambda a: __import__("torch").from_numpy(a), (hs, hm))
        return batch


def make_sampler(self, datasets, seed):
    return ForeignHindsight(datasets, context=self.config.model.context, seed=seed)


maigdt_module.MAIGDTLearner.make_sampler = make_sampler
if (out / "checkpoint.safetensors").exists():
    train_offline(None, None, None, out, resume=True, progress=False)
else:
    base = resume_info("runs/diag_maigdt_s4only_hw1")
    learner = MAIGDTOfflineConfig(MAIGDTConfig(history_weight=1.0), demo="runs/table2/demos/demos_4_n2_apf_10.npz")
    cfg = OfflineConfig(scenario="4", n_agents=2, steps=steps, seed=0, eval_every=1000, eval_episodes=5,
                        eval_seed=100000, checkpoint_every=1000, randomize=True, torch_threads=1)
    train_offline(learner, cfg, "runs/table2/datasets/expert_s4_n2.npz", out,
                  reference=NormalisedReward(**base["reference"]), progress=False)
