"""Copy a MAIGDT run's policy into the package as shipped weights, halved to float16.

``python tools/ship_maigdt.py RUN fisher/learn/pretrained/maigdt_s1_n2.safetensors``

The transformer weights are stored as float16 (2.4 MB instead of 4.9 MB a model) and
cast back to float32 when loaded (:func:`fisher.learn.checkpoint.load_module`); the
observation scaler, the action box and the conditioning demonstration stay float32.
Prints the largest difference of the shipped model's actions from the run's over the
demonstration's own observations (m/s, rad/s).
"""
import sys
from pathlib import Path

import numpy as np
import torch

from fisher.learn.checkpoint import load_checkpoint, save_checkpoint
from fisher.learn.maigdt import KIND, MAIGDTPolicy, load_maigdt
from fisher.learn.policy import POLICY_FILE

KEEP_FP32 = ("model/obs_mean", "model/obs_std", "model/act_centre", "model/act_scale", "demonstration")


def main(run: str, dest: str) -> None:
    torch.set_num_threads(1)
    src = Path(run) / POLICY_FILE
    arrays, meta = load_checkpoint(src, KIND)
    half = {k: (v if k in KEEP_FP32 or v.dtype != np.float32 else v.astype(np.float16)) for k, v in arrays.items()}
    out = Path(dest)
    save_checkpoint(out, half, {k: v for k, v in meta.items() if k not in ("format", "format_version")})
    (m32, demo), (m16, _) = load_maigdt(src), load_maigdt(out)
    p32, p16 = MAIGDTPolicy(m32, demo), MAIGDTPolicy(m16, demo)
    diff = max(float(np.abs(p32.act(o) - p16.act(o)).max()) for o in demo[:200])
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB); largest action difference over 200 steps: {diff:.2e}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
