"""The ``fisher`` command line.

    fisher simulate --scenario 4 --agents 3 --sim sim2 --policy pursuit --seed 0 --out DIR
    fisher scenarios [--plot FILE.png]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _output_dir(value: str) -> Path:
    """The --out folder: created if its parent exists; a missing parent is an error
    (it is usually a typo, and silently creating a tree hides it)."""
    out = Path(value)
    if out.exists() and not out.is_dir():
        raise SystemExit(f"error: --out {value!r} exists and is not a folder")
    if not out.exists():
        if not out.parent.exists():
            raise SystemExit(f"error: --out {value!r}: parent folder {str(out.parent)!r} does not exist")
        out.mkdir()
    return out


def _agents(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--agents must be an integer >= 2, got {value!r}") from None
    if n < 2:
        raise argparse.ArgumentTypeError(f"--agents must be an integer >= 2, got {n}")
    return n


def _seed(value: str) -> int:
    try:
        s = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0, got {value!r}") from None
    if s < 0:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0, got {s}")
    return s


POLICIES = ("pursuit",)


def make_policy(name: str):
    """A controller by name (the experts of fisher.experts register here as they arrive)."""
    if name == "pursuit":
        from fisher.experts.pursuit import PursuitPolicy
        return PursuitPolicy()
    raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")


def cmd_simulate(args) -> int:
    from fisher.eval.metrics import metrics, metrics_table, write_metrics_json
    from fisher.eval.plots import plot_time_series, plot_trajectories
    from fisher.eval.rollout import rollout
    from fisher.sim.env import make_env

    out = _output_dir(args.out)
    env = make_env(args.scenario, args.agents, sim=args.sim, randomize=args.randomize,
                   reward_setting=args.reward_setting)
    record = rollout(env, make_policy(args.policy), seed=args.seed, progress=not args.quiet)
    m = metrics(record)
    record.save(out / "record.npz")
    write_metrics_json(dict(m, scenario=record.scenario, n_agents=record.n_agents, sim=record.sim,
                            controller=record.controller, seed=record.seed, steps=record.n_steps,
                            termination_reason=record.termination_reason), out / "metrics.json")
    plot_trajectories(record, path=out / "trajectory.png")
    plot_time_series(record, path=out / "time_series.png")
    print(f"scenario {record.scenario}, N = {record.n_agents}, {record.sim}, {record.controller}, "
          f"seed {record.seed}: {record.n_steps} steps ({record.n_steps * record.dt_s:.1f} s), "
          f"ended by {record.termination_reason or 'nothing'}")
    print(metrics_table({args.policy: m}))
    print(f"wrote {out / 'record.npz'}, metrics.json, trajectory.png, time_series.png")
    return 0


def cmd_scenarios(args) -> int:
    from fisher.sim.scenarios import get_scenario, list_scenarios
    for name in list_scenarios():
        s = get_scenario(name)
        kind = f"generator {s.generator}" if s.generator else (
            f"{len(s.obstacles)} obstacle(s), path {s.path_length_m():.0f} m")
        print(f"{name:>6}  {kind:<32} {s.description}")
    if args.plot:
        from fisher.eval.scenario_plots import plot_all_scenarios
        plot_all_scenarios(args.plot)
        print(f"wrote {args.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fisher", description="Multi-AUV target tracking: simulators, experts, metrics")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run one episode with a controller and write record, metrics and plots")
    s.add_argument("--scenario", default="1", help="1-5, G1, G2, 2-cw, 2-ccw, or a scenario JSON file")
    s.add_argument("--agents", type=_agents, default=2, help="number of AUVs (>= 2)")
    s.add_argument("--sim", choices=("sim1", "sim2"), default="sim2")
    s.add_argument("--policy", choices=POLICIES, default="pursuit")
    s.add_argument("--seed", type=_seed, default=0)
    s.add_argument("--out", required=True, help="output folder (created if its parent exists)")
    s.add_argument("--reward-setting", choices=("cooperative", "mixed", "split"), default="cooperative")
    s.add_argument("--randomize", action="store_true", help="randomise the scenario (demonstration diversity)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)
    c = sub.add_parser("scenarios", help="list the built-in scenarios")
    c.add_argument("--plot", help="also draw every scenario into this PNG file")
    c.set_defaults(func=cmd_scenarios)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
