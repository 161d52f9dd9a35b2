"""A policy on held-out randomised layouts: per episode the ending and the six metrics, then a
summary with the normalised reward (against the random policy and APF on the same seeds).

    python tools/heldout_metrics.py POLICY --scenario 4 --agents 2 [--episodes 10] [--seed 200000]
                                    [--demo DEMOS.npz]

POLICY: a MAIGDT run folder or policy file (conditioned on the first episode of --demo, or on
the demonstration stored with it), or any spec ``fisher evaluate`` takes (apf, madac:RUN, ...).
Prints one JSON line per episode and a last line with ``"summary"``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def build(policy: str, demo: str | None):
    from fisher.policies import make_policy
    path = Path(policy)
    file = path / "policy.safetensors" if path.is_dir() else path
    if file.is_file():
        from fisher.learn.policy import policy_algorithm
        algorithm = policy_algorithm(file)
        if algorithm == "maigdt":
            from fisher.learn.maigdt import MAIGDTPolicy, load_maigdt, load_maigdt_policy
            if demo is None:
                return load_maigdt_policy(file, name="maigdt")
            from fisher.data.dataset import load_dataset
            model, _ = load_maigdt(file)
            return MAIGDTPolicy(model, load_dataset(demo).episodes[0], name="maigdt")
        return make_policy(f"{algorithm}:{file}")
    return make_policy(policy)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("policy")
    ap.add_argument("--scenario", default="4")
    ap.add_argument("--agents", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=200000)
    ap.add_argument("--demo", default=None)
    args = ap.parse_args()
    import torch
    torch.set_num_threads(1)
    from fisher.data.rollout import rollout
    from fisher.eval.metrics import metrics
    from fisher.learn.evaluate import NormalisedReward, policy_returns, random_returns, record_return
    from fisher.policies import make_policy
    from fisher.sim.env import make_env

    env = make_env(args.scenario, args.agents, sim="sim2", randomize=True)
    seeds = list(range(args.seed, args.seed + args.episodes))
    policy = build(args.policy, args.demo)
    rows = []
    for s in seeds:
        rec = rollout(env, policy, seed=s)
        m = dict(metrics(rec), seed=s, steps=rec.n_steps, ending=rec.termination_reason,
                 ret=record_return(rec, env.max_steps))
        rows.append(m)
        print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in m.items()}), flush=True)
    rand = random_returns(env.scenario, args.agents, env.config, seeds)
    apf = policy_returns(make_policy("apf"), env.scenario, args.agents, env.config, seeds)
    ref = NormalisedReward(float(rand.mean()), float(apf.mean()))
    ends = [r["ending"] for r in rows]
    danger = [r["danger_time_s"] for r in rows]
    print(json.dumps({"summary": args.policy, "demo": args.demo, "scenario": args.scenario, "agents": args.agents,
                      "seeds": [seeds[0], seeds[-1]], "normalised_reward": round(ref([r["ret"] for r in rows]), 3),
                      "full": ends.count("time_limit"), "collision": ends.count("collision"),
                      "target_lost": ends.count("target_lost"), "danger_mean_s": round(float(np.mean(danger)), 2),
                      "danger_zero": int(sum(d == 0 for d in danger)),
                      "min_distance_mean": round(float(np.mean([r["min_distance_mean"] for r in rows])), 2)}),
          flush=True)


if __name__ == "__main__":
    main()
