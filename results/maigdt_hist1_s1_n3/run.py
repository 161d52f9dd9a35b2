"""MAIGDT history_weight experiment: the 20k baseline's data, demo, seed and reference; only history_weight differs."""
import sys
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
from fisher.learn.offline import OfflineConfig, resume_info, train_offline
from pathlib import Path
w, steps, out = float(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
base = resume_info("runs/maigdt_s1_n3_seed0_20k")
if (out / "checkpoint.safetensors").exists():
    train_offline(None, None, None, out, resume=True, progress=False)
else:
    learner = MAIGDTOfflineConfig(MAIGDTConfig(history_weight=w), demo="runs/demos/demos_1_n3_apf.npz")
    cfg = OfflineConfig(scenario="1", n_agents=3, steps=steps, seed=0, eval_every=1000, eval_episodes=5,
                        eval_seed=100000, checkpoint_every=1000, randomize=True, torch_threads=1)
    train_offline(learner, cfg, "runs/stage2/expert_s1_n3_v2.npz", out, reference=NormalisedReward(**base["reference"]),
                  progress=False)
