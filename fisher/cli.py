"""The ``fisher`` command line.

    fisher simulate --scenario 4 --agents 3 --sim sim2 --policy pursuit --seed 0 --out DIR
    fisher scenarios [--plot FILE.png]
    fisher demos --scenario 1 --agents 2 --episodes 10 --out DIR [--expert apf|mpc]
    fisher compare --scenario 4 --agents 2 --controllers apf,mpc,pursuit --episodes 5 --seed 0 --out DIR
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


def _int_at_least(option: str, low: int):
    """An argparse type: an integer >= ``low``, with an error naming ``option``."""
    def parse(value: str) -> int:
        try:
            n = int(value)
        except ValueError:
            n = None
        if n is None or n < low:
            raise argparse.ArgumentTypeError(f"{option} must be an integer >= {low}, got {value!r}")
        return n
    return parse


_agents = _int_at_least("--agents", 2)
_seed = _int_at_least("--seed", 0)
_episodes = _int_at_least("--episodes", 1)

POLICIES = ("pursuit", "apf", "mpc")


def make_policy(name: str, sim: str = "sim2"):
    """A controller by name.  "apf" plans in sim1; in sim2 it runs through the
    sim2sim tracker.  "mpc" plans on the Fossen model and runs in sim2 only."""
    if name == "pursuit":
        from fisher.experts.pursuit import PursuitPolicy
        return PursuitPolicy()
    if name == "apf":
        from fisher.experts.apf import APFPolicy
        if sim == "sim1":
            return APFPolicy()
        from fisher.experts.sim2sim import Sim2SimPolicy
        return Sim2SimPolicy(APFPolicy())
    if name == "mpc":
        if sim != "sim2":
            raise ValueError("policy 'mpc' runs in sim2 only (it plans on the Fossen model)")
        from fisher.experts.mpc import MPCPolicy
        return MPCPolicy()
    raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")


def _controllers(value: str) -> list[str]:
    names = [v.strip() for v in value.split(",") if v.strip()]
    bad = [n for n in names if n not in POLICIES]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"--controllers must be a comma list of {POLICIES}, got {value!r}")
    return names


def cmd_simulate(args) -> int:
    from fisher.eval.metrics import metrics, metrics_table, write_metrics_json
    from fisher.eval.plots import plot_time_series, plot_trajectories
    from fisher.eval.rollout import rollout
    from fisher.sim.env import make_env

    out = _output_dir(args.out)
    env = make_env(args.scenario, args.agents, sim=args.sim, randomize=args.randomize,
                   reward_setting=args.reward_setting)
    record = rollout(env, make_policy(args.policy, args.sim), seed=args.seed, progress=not args.quiet)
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


def cmd_demos(args) -> int:
    from fisher.eval.plots import plot_trajectories
    from fisher.experts.demos import record_demonstrations, save_dataset
    from fisher.sim.env import make_env
    from fisher.sim.scenarios import get_scenario

    out = _output_dir(args.out)
    scenario = get_scenario(args.scenario)
    seeds = range(args.seed, args.seed + args.episodes)
    # Diversity (Section V-B): path jitter, deviations, obstacle jitter and radius, target speed.
    ds = record_demonstrations(lambda: make_env(scenario, args.agents, sim="sim2", randomize=not args.nominal),
                               make_policy(args.expert, "sim2"), seeds, scenario=scenario.name,
                               expert=args.expert, randomize=not args.nominal, progress=not args.quiet)
    name = f"demos_{scenario.name}_n{args.agents}_{args.expert}.npz"
    save_dataset(ds, out / name)
    plot_trajectories(ds.episodes, labels=[f"seed {r.seed}" for r in ds.episodes], path=out / (name[:-4] + ".png"))
    ends = [r.termination_reason for r in ds.episodes]
    print(f"wrote {out / name}: {len(ds.episodes)} episodes, "
          f"{sum(r.n_steps for r in ds.episodes)} steps; endings: {', '.join(ends)}")
    return 0


def cmd_compare(args) -> int:
    import csv

    from fisher.eval.metrics import METRIC_KEYS, aggregate, metrics, metrics_table
    from fisher.eval.plots import plot_trajectories
    from fisher.eval.rollout import rollout
    from fisher.sim.env import make_env
    from fisher.sim.scenarios import get_scenario
    from fisher.sim.record import atomic_write

    out = _output_dir(args.out)
    scenario = get_scenario(args.scenario)
    seeds = list(range(args.seed, args.seed + args.episodes))
    rows, firsts = {}, []
    (out / "records").mkdir(exist_ok=True)
    for name in args.controllers:
        env = make_env(scenario, args.agents, sim="sim2", randomize=args.randomize)
        policy = make_policy(name, "sim2")
        per_ep = []
        for seed in seeds:
            rec = rollout(env, policy, seed=seed, progress=not args.quiet)
            rec.save(out / "records" / f"{name}_seed{seed}.npz")
            per_ep.append(metrics(rec))
            if seed == seeds[0]:
                firsts.append(rec)
                plot_trajectories(rec, path=out / f"trajectory_{name}.png")
        rows[name] = aggregate(per_ep)
    with atomic_write(out / "metrics.csv") as f:
        lines = []
        header = ["controller"] + [k for key in METRIC_KEYS for k in (key, key + "_std")]
        lines.append(",".join(header))
        for name, agg in rows.items():
            lines.append(",".join([name] + [repr(float(agg[k])) for k in header[1:]]))
        f.write(("\n".join(lines) + "\n").encode())
    plot_trajectories(firsts, labels=list(rows), path=out / "overlay.png")
    print(f"scenario {scenario.name}, N = {args.agents}, sim2, seeds {seeds[0]}..{seeds[-1]}")
    print(metrics_table(rows))
    print(f"wrote {out / 'metrics.csv'}, trajectory_<controller>.png, overlay.png, records/")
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
    d = sub.add_parser("demos", help="record expert demonstrations (sim2) as a dataset")
    d.add_argument("--scenario", default="1")
    d.add_argument("--agents", type=_agents, default=2)
    d.add_argument("--episodes", type=_episodes, default=10)
    d.add_argument("--expert", choices=("apf", "mpc"), default="apf")
    d.add_argument("--seed", type=_seed, default=0, help="first episode seed; episode k uses seed + k")
    d.add_argument("--nominal", action="store_true", help="no randomisation (default: randomised for diversity)")
    d.add_argument("--out", required=True)
    d.add_argument("--quiet", action="store_true")
    d.set_defaults(func=cmd_demos)
    m = sub.add_parser("compare", help="run several controllers in sim2 on the same seeds; Table II-style metrics")
    m.add_argument("--scenario", default="4")
    m.add_argument("--agents", type=_agents, default=2)
    m.add_argument("--controllers", type=_controllers, default=["apf", "mpc", "pursuit"])
    m.add_argument("--episodes", type=_episodes, default=5)
    m.add_argument("--seed", type=_seed, default=0)
    m.add_argument("--randomize", action="store_true")
    m.add_argument("--out", required=True)
    m.add_argument("--quiet", action="store_true")
    m.set_defaults(func=cmd_compare)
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
