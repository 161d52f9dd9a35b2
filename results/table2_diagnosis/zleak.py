"""Diagnosis: how much MAIGDT's current-step action MSE rests on z (the hindsight of the same trajectory)."""
import sys
import numpy as np, torch
torch.set_num_threads(1); torch.manual_seed(0)
from fisher.data.dataset import load_dataset
from fisher.learn.buffers import TrajectoryWindows
from fisher.learn.maigdt import load_maigdt
model, _ = load_maigdt(sys.argv[1])
files = sys.argv[2].split(",")
win = TrajectoryWindows([load_dataset(f) for f in files], context=model.config.context, seed=1)
b = win.sample(2048)
B = len(b["length"]); rows, cur = torch.arange(B), b["length"] - 1
with torch.no_grad():
    z = model.encode(b["hindsight"], b["hindsight_mask"], b["agent"])
    tgt = model.normalise_action(b["actions"])[rows, cur]
    def mse(zz):
        p = model.normalise_action(model.policy(zz, b["states"], b["actions"], b["agent"]))[rows, cur]
        return float(((p - tgt) ** 2).mean())
    perm = torch.randperm(B)
    zero = model.encode(b["hindsight"][perm], b["hindsight_mask"][perm], b["agent"])
    prev = model.normalise_action(b["actions"])[rows, (cur - 1).clamp(min=0)]
    print(f"own z {mse(z):.4f} | z of another window {mse(zero):.4f} | mean z {mse(z.mean(0, keepdim=True).expand_as(z)):.4f}"
          f" | copy previous action {float(((prev - tgt) ** 2).mean()):.4f} | predict mean {float(((tgt - tgt.mean(0)) ** 2).mean()):.4f}")
