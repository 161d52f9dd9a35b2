"""Tracking RMS of the RL tracker next to the LQR tracker, through sim2sim with the APF expert.

For each scenario: one sim2 episode (default current and sonar noise) of
``Sim2SimPolicy(APFPolicy(), tracker)`` with N AUVs and the given seed, once
with the LQR :class:`~fisher.experts.tracker.WaypointTracker` and once with
the RL tracker; the distance of every AUV from its sim1 reference at every
step (``tracking_error_m``) gives the RMS over all AUVs and steps after the
first ``--transient`` seconds (as tests/test_tracker.py: the AUVs start at
rest facing +x whatever the current), the RMS over the whole episode and the
peak.  Writes a CSV and prints a markdown table.

    python tools/rl_tracker_rms.py --out results/rl_tracker/rms.csv
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from fisher.data.rollout import rollout
from fisher.experts.apf import APFPolicy
from fisher.experts.sim2sim import Sim2SimPolicy
from fisher.experts.tracker import WaypointTracker
from fisher.learn.rl_tracker import make_rl_tracker
from fisher.sim.env import make_env

FIELDS = ("scenario", "tracker", "n_agents", "seed", "steps", "end", "rms_after_transient_m", "rms_full_m",
          "peak_after_transient_m", "wall_s")


def measure(scenario: str, tracker_kind: str, n_agents: int, seed: int, transient_s: float, rl_spec: str) -> dict:
    env = make_env(scenario, n_agents, sim="sim2", seed=seed)
    tracker = WaypointTracker.for_env(env) if tracker_kind == "lqr" else make_rl_tracker(rl_spec, env)
    policy = Sim2SimPolicy(APFPolicy(), tracker=tracker)
    t0 = time.perf_counter()
    rec = rollout(env, policy, seed=seed)
    wall = time.perf_counter() - t0
    err = rec.extras["tracking_error_m"]
    skip = int(round(transient_s / env.config.dt_s))
    return {"scenario": scenario, "tracker": tracker_kind, "n_agents": n_agents, "seed": seed, "steps": len(err),
            "end": rec.termination_reason, "rms_after_transient_m": float(np.sqrt(np.mean(err[skip:] ** 2))),
            "rms_full_m": float(np.sqrt(np.mean(err ** 2))), "peak_after_transient_m": float(err[skip:].max()),
            "wall_s": round(wall, 2)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenarios", nargs="+", default=["1", "2", "3", "4", "5"])
    p.add_argument("--agents", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--transient", type=float, default=5.0, help="seconds left out of the first RMS")
    p.add_argument("--rl", default="rl", help="RL tracker spec: 'rl' (shipped) or 'rl:PATH'")
    p.add_argument("--out", type=Path, default=None, help="CSV to write")
    a = p.parse_args(argv)
    rows = [measure(s, kind, a.agents, a.seed, a.transient, a.rl) for s in a.scenarios for kind in ("lqr", "rl")]
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        with open(a.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
    print(f"| scenario | LQR RMS after {a.transient:g} s (m) | RL RMS after {a.transient:g} s (m) | LQR RMS full (m) "
          f"| RL RMS full (m) | LQR peak (m) | RL peak (m) | end (LQR / RL) |")
    print("|---|---|---|---|---|---|---|---|")
    by = {(r["scenario"], r["tracker"]): r for r in rows}
    for s in a.scenarios:
        lq, rl = by[(s, "lqr")], by[(s, "rl")]
        print(f"| {s} | {lq['rms_after_transient_m']:.4f} | {rl['rms_after_transient_m']:.4f} | {lq['rms_full_m']:.4f} "
              f"| {rl['rms_full_m']:.4f} | {lq['peak_after_transient_m']:.3f} | {rl['peak_after_transient_m']:.3f} "
              f"| {lq['end']} / {rl['end']} |")


if __name__ == "__main__":
    main()
