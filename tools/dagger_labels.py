"""Statistics of DAgger label files: how far the labels are from the applied actions, how many sit at
the turn-rate limit, whether the speed labels follow the target's speed, and which barrier of the
CBF filter changed them.

Usage: python tools/dagger_labels.py FILE.npz [...]

FILE: a dataset written by ``fisher collect --label-with`` or by a DAgger iteration of
``fisher reproduce table2|table3`` (recorded actions the labels, ``applied_action`` in the extras).
The slopes are least-squares fits, per episode, of the mean speed label (and of the mean applied
speed) against the target's speed, in m/s per m/s.
"""
import sys

import numpy as np

from fisher.data.dataset import load_dataset
from fisher.table1 import W_MAX_RADPS

W_LIMIT_FRACTION = 0.99  # a turn-rate label this close to the box's bound counts as at the limit


def summary(path: str) -> dict:
    ds = load_dataset(path)
    if not ds.episodes or "applied_action" not in ds.episodes[0].extras:
        raise SystemExit(f"{path}: no applied_action in its extras; not a DAgger label file")
    labels = np.concatenate([r.actions.reshape(-1, 2) for r in ds.episodes])
    applied = np.concatenate([r.extras["applied_action"].reshape(-1, 2) for r in ds.episodes])
    w_max = W_MAX_RADPS  # the env's turn-rate bound (Table I)
    speed = np.array([np.hypot(*r.target_vel[0]) for r in ds.episodes])
    v_label = np.array([r.actions[..., 0].mean() for r in ds.episodes])
    v_applied = np.array([r.extras["applied_action"][..., 0].mean() for r in ds.episodes])
    out = {
        "episodes": len(ds.episodes), "auv_steps": len(labels),
        "endings": {k: sum(r.termination_reason == k for r in ds.episodes)
                    for k in sorted({r.termination_reason for r in ds.episodes})},
        "mean_abs_dv_mps": float(np.abs(labels[:, 0] - applied[:, 0]).mean()),
        "mean_abs_dw_radps": float(np.abs(labels[:, 1] - applied[:, 1]).mean()),
        "w_at_limit_labels": float(np.mean(np.abs(labels[:, 1]) >= W_LIMIT_FRACTION * w_max)),
        "w_at_limit_applied": float(np.mean(np.abs(applied[:, 1]) >= W_LIMIT_FRACTION * w_max)),
        "v_label_5_50_95": np.quantile(labels[:, 0], [0.05, 0.5, 0.95]).round(2).tolist(),
        "v_applied_5_50_95": np.quantile(applied[:, 0], [0.05, 0.5, 0.95]).round(2).tolist(),
    }
    if len(ds.episodes) > 2 and np.ptp(speed) > 0:
        out["slope_label"] = float(np.polyfit(speed, v_label, 1)[0])
        out["slope_applied"] = float(np.polyfit(speed, v_applied, 1)[0])
    if "label_barriers" in ds.episodes[0].extras:
        b = np.concatenate([r.extras["label_barriers"].ravel() for r in ds.episodes])
        out["barrier_share"] = {"obstacle": float(np.mean(b == 1)), "auv": float(np.mean(b == 2)),
                                "both": float(np.mean(b == 3))}
    return out


def main(argv):
    if not argv:
        sys.exit(__doc__)
    for path in argv:
        s = summary(path)
        print(path)
        for k, v in s.items():
            print(f"  {k}: {round(v, 3) if isinstance(v, float) else v}")


if __name__ == "__main__":
    main(sys.argv[1:])
