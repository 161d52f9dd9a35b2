"""The ``fisher`` command line.

    fisher simulate --scenario 4 --agents 3 --sim sim2 --policy pursuit --seed 0 --out DIR
    fisher scenarios [--plot FILE.png]
    fisher demos --scenario 1 --agents 2 --episodes 10 --out DIR [--expert apf|mpc]
    fisher collect --policy RUN --scenario 1 --agents 2 --episodes 10 --out FILE.npz
    fisher evaluate --policy RUN --scenario 1 --agents 2 --episodes 20 [--seed 200000] [--out FILE.json]
    fisher reproduce fig6 --out DIR [--quick] [--backend local --workers 2 | --backend ray [--address ADDR]]
    fisher reproduce datasets --out DIR [--agents 3,4] [--algorithms madac|sac-ctde] [--shipped-sources]
    fisher pipeline --scenario 1 --agents 2 --out RUN [--quick]
    fisher compare --scenario 4 --agents 2 --controllers apf,mpc,pursuit --episodes 5 --seed 0 --out DIR
    fisher train madac --scenario 1 --agents 2 --demos DATASET --episodes 120 --seed 0 --out RUN
    fisher train sac-ctde --scenario 4 --agents 2 --reward-setting mixed --episodes 120 --seed 0 --out RUN
    fisher train madac --resume RUN
    fisher train cql --dataset FILE [--dataset FILE2 ...] --scenario 1 --agents 2 --steps 20000 --seed 0 --out RUN
    fisher train maigdt --dataset FILE [--demo DEMOS] [--init POLICY] --scenario 1 --agents 2 --steps 20000 --out RUN

Every command checks all of its inputs (arguments, scenario file, policy
specs, output paths) before it does any work or writes anything.  Exit codes:
0 success, 2 bad input (one line naming the parameter, the value and what is
allowed), 1 a failure while running, 130 interrupted (Ctrl-C).  The ``--out``
folder is created only once the inputs are valid.
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from pathlib import Path

from fisher.learn.names import ALGORITHMS as TRAIN_ALGORITHMS
from fisher.learn.names import CRITICS
from fisher.learn.names import OFFLINE as OFFLINE_ALGORITHMS
from fisher.experiments.names import EXPERIMENTS as REPRODUCIBLE
from fisher.experiments.names import DAGGER_EPISODES, DAGGER_EPISODES_QUICK, DAGGER_LABELLERS, MAX_DAGGER, STAGE2
from fisher.learn.runfiles import MAX_RUN_SEED
from fisher.sim.batch import MAX_SEED
from fisher.sim.names import REWARD_SETTINGS, SIMS

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(Exception):
    """Bad input found while checking a command's inputs (exit code 2)."""


class RunError(Exception):
    """A failure while running a command whose inputs were valid (exit code 1)."""


# ------------------------------------------------------------ argument types
def _int_in(option: str, low: int, high: int):
    """An argparse type: an integer in [low, high), with an error naming ``option``."""
    def parse(value: str) -> int:
        try:
            n = int(value)
        except ValueError:
            n = None
        if n is None or not low <= n < high:
            raise argparse.ArgumentTypeError(f"{option} must be an integer in [{low}, {high}), got {value!r}")
        return n
    return parse


_agents = _int_in("--agents", 2, 65)
_seed = _int_in("--seed", 0, MAX_SEED // 2)  # room for the seeds of the following episodes
_run_seed = _int_in("--seed", 0, MAX_RUN_SEED + 1)  # a training run's seed (its env seeds: learn.runfiles)
_episodes = _int_in("--episodes", 1, 100_001)


def _controllers(value: str) -> list[str]:
    from fisher.policies import policy_names
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"--controllers must be a comma list of {list(policy_names())}, "
                                         f"got {value!r}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"--controllers lists {repeated} more than once, got {value!r}")
    return names


def _float_in(option: str, low: float, high: float):
    """An argparse type: a number in [low, high), with an error naming ``option``."""
    def parse(value: str) -> float:
        try:
            x = float(value)
        except ValueError:
            x = float("nan")
        if not low <= x < high:
            raise argparse.ArgumentTypeError(f"{option} must be a number in [{low}, {high}), got {value!r}")
        return x
    return parse



def _action_noise(value: str) -> float:
    """--action-noise: a fraction of each action's half range, in [0, 1]."""
    try:
        x = float(value)
    except ValueError:
        x = float("nan")
    if not 0.0 <= x <= 1.0:
        raise argparse.ArgumentTypeError(f"--action-noise must be a number in [0, 1] (a fraction of each action's "
                                         f"half range), got {value!r}")
    return x

def _int_list(option: str):
    """An argparse type: a comma list of integers, e.g. ``2,4``."""
    def parse(value: str) -> list[int]:
        try:
            items = [int(v) for v in value.split(",") if v.strip()]
        except ValueError:
            items = []
        if not items:
            raise argparse.ArgumentTypeError(f"{option} must be a comma list of integers, e.g. 0,1,2; got {value!r}")
        return items
    return parse


def _scenario_list(option: str):
    """An argparse type: a comma list of scenario names, e.g. ``1,2,3,4,5`` (checked by the plan)."""
    def parse(value: str) -> tuple[str, ...]:
        items = tuple(v.strip() for v in value.split(",") if v.strip())
        if not items:
            raise argparse.ArgumentTypeError(f"{option} must be a comma list of scenarios, e.g. 1,2,3,4,5; got "
                                             f"{value!r}")
        return items
    return parse


# ------------------------------------------------------------ input checks
def _check_out(value: str) -> Path:
    """The --out folder, not yet created: an existing folder, or a new name in an existing folder
    (a missing parent is usually a typo, and silently creating a tree hides it)."""
    out = Path(value)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {value!r} exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise UsageError(f"--out {value!r}: parent folder {str(out.parent)!r} does not exist")
    return out


def _check_scenario(value: str):
    from fisher.sim.scenarios import get_scenario
    try:
        return get_scenario(value)
    except (ValueError, OSError) as e:  # OSError: a missing, unreadable or folder path
        raise UsageError(f"--scenario {value!r}: {e}") from None


def _check_policy(option: str, spec: str, sim: str):
    """The policy a spec names, built now (a learned policy's file is read and checked here)."""
    from fisher.policies import make_policy, one_inference_thread
    try:
        policy = make_policy(spec, sim)
    except (ValueError, OSError) as e:
        raise UsageError(f"{option} {spec!r}: {e}") from None
    one_inference_thread()
    return policy


def _check_fits(option: str, spec: str, policy, env) -> None:
    """A learned policy must fit the env (N, observation size, action box; ``pretrained``: that
    weights ship for the scenario and N): checked before any episode runs."""
    check = getattr(policy, "check_env", None)
    if check is not None:
        try:
            check(env)
        except (ValueError, OSError) as e:
            raise UsageError(f"{option} {spec!r}: {e}") from None


def _check_env(scenario, n_agents: int, sim: str, **overrides):
    """Build the env now, so that a bad configuration is an input error."""
    from fisher.sim.env import make_env
    try:
        return make_env(scenario, n_agents, sim=sim, **overrides)
    except (ValueError, TypeError) as e:
        raise UsageError(f"environment: {e}") from None


def _file_label(spec: str) -> str:
    """A file-name-safe label of a policy spec: ``madac:/runs/x`` -> ``madac-x``."""
    name, _, arg = spec.partition(":")
    text = f"{name}-{Path(arg).name}" if arg else name
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text)[:60]


def _make_out(out: Path) -> Path:
    out.mkdir(exist_ok=True)
    return out


def _report_kept(path: Path, mtime_before: int | None) -> None:
    """After a stopped recording: what its file holds (only if this run wrote it)."""
    from fisher.data.dataset import load_dataset
    if path.exists() and path.stat().st_mtime_ns != mtime_before:
        kept = load_dataset(path).metadata["n_episodes"]
        print(f"stopped: {path} holds the {kept} episode(s) finished before", file=sys.stderr)
    elif mtime_before is not None:
        print(f"stopped before the first episode ended: {path} is still the earlier file", file=sys.stderr)


def _ended_badly(record) -> None:
    if record.termination_reason == "numerical_divergence":
        raise RunError(f"seed {record.seed}: the simulation diverged at step {record.n_steps}; dt_s is too long for "
                       "the integrator (see fisher.dynamics.stability.max_stable_dt) or the vehicle parameters are off")


# ------------------------------------------------------------ commands
def cmd_simulate(args) -> int:
    from fisher.data.rollout import rollout
    from fisher.eval.metrics import metrics, metrics_table, write_metrics_json
    from fisher.eval.plots import plot_time_series, plot_trajectories

    out = _check_out(args.out)
    scenario = _check_scenario(args.scenario)
    policy = _check_policy("--policy", args.policy, args.sim)
    env = _check_env(scenario, args.agents, args.sim, randomize=args.randomize, reward_setting=args.reward_setting)
    _check_fits("--policy", args.policy, policy, env)
    record = rollout(env, policy, seed=args.seed, progress=not args.quiet)
    _ended_badly(record)
    m = metrics(record)
    _make_out(out)
    record.save(out / "record.npz")
    write_metrics_json(dict(m, scenario=record.scenario, n_agents=record.n_agents, sim=record.sim,
                            controller=record.controller, seed=record.seed, steps=record.n_steps,
                            termination_reason=record.termination_reason), out / "metrics.json")
    plot_trajectories(record, path=out / "trajectory.png")
    plot_time_series(record, path=out / "time_series.png")
    print(f"scenario {record.scenario}, N = {record.n_agents}, {record.sim}, {record.controller}, "
          f"seed {record.seed}: {record.n_steps} steps ({record.n_steps * record.dt_s:.1f} s), "
          f"ended by {record.termination_reason or 'nothing'}")
    print(metrics_table({args.policy.strip(): m}))
    print(f"wrote {out / 'record.npz'}, metrics.json, trajectory.png, time_series.png")
    return EXIT_OK


def cmd_scenarios(args) -> int:
    from fisher.sim.scenarios import get_scenario, list_scenarios
    if args.plot:
        from fisher.eval.plots import check_figure_path
        try:
            check_figure_path(args.plot)
        except ValueError as e:
            raise UsageError(f"--plot: {e}") from None
    for name in list_scenarios():
        s = get_scenario(name)
        kind = f"generator {s.generator}" if s.generator else (
            f"{len(s.obstacles)} obstacle(s), path {s.path_length_m():.0f} m")
        print(f"{name:>6}  {kind:<32} {s.description}")
    if args.plot:
        from fisher.eval.scenario_plots import plot_all_scenarios
        plot_all_scenarios(args.plot)
        print(f"wrote {args.plot}")
    return EXIT_OK


def cmd_demos(args) -> int:
    from fisher.data.dataset import record_dataset
    from fisher.eval.plots import plot_trajectories

    out = _check_out(args.out)
    scenario = _check_scenario(args.scenario)
    spec = args.expert.strip()
    if args.tracker == "rl":
        if spec != "apf":
            raise UsageError(f"--tracker rl: the sim2sim tracker flies the apf expert's plan; --expert {spec!r} "
                             "has no tracker")
        spec = "apf-rl"
    policy = _check_policy("--expert", spec, "sim2")
    if args.action_noise:
        from fisher.experts.dart import NoisyExpert
        policy = NoisyExpert(policy, args.action_noise)
    # Diversity (Section V-B): path jitter, deviations, obstacle jitter and radius, target speed.
    env = _check_env(scenario, args.agents, "sim2", randomize=not args.nominal)
    seeds = range(args.seed, args.seed + args.episodes)
    dart = f"_dart{args.action_noise:g}" if args.action_noise else ""
    name = f"demos_{scenario.name}_n{args.agents}_{_file_label(spec)}{dart}.npz"
    _make_out(out)
    before = (out / name).stat().st_mtime_ns if (out / name).exists() else None
    try:
        # The file is rewritten after every episode: an interrupt keeps the episodes done.
        ds = record_dataset(env, policy, seeds, scenario=scenario.name, expert=spec, randomize=not args.nominal,
                            path=out / name, progress=not args.quiet, check=_ended_badly,
                            labels="expert_action" if args.action_noise else None)
    except (KeyboardInterrupt, RunError):
        _report_kept(out / name, before)
        raise
    plot_trajectories(ds.episodes, labels=[f"seed {r.seed}" for r in ds.episodes], path=out / (name[:-4] + ".png"))
    ends = [r.termination_reason for r in ds.episodes]
    print(f"wrote {out / name}: {len(ds.episodes)} episodes, "
          f"{sum(r.n_steps for r in ds.episodes)} steps; endings: {', '.join(ends)}")
    return EXIT_OK


def _check_learned_policy(args, scenario):
    """(spec, policy, env) for ``--policy`` (a spec, or a bare run folder or policy file, read
    as its own algorithm) in a sim2 env of ``--agents`` AUVs (randomised unless ``--nominal``);
    a learned policy trained for another N or observation size is refused."""
    spec = args.policy.strip()
    if ":" not in spec and Path(spec).exists():  # a bare run folder or policy file: its own algorithm
        from fisher.learn.policy import policy_algorithm
        try:
            # "./" keeps a folder named like a keyword (pretrained) a path
            spec = f"{policy_algorithm(spec)}:{spec if '/' in spec else './' + spec}"
        except (ValueError, OSError) as e:
            raise UsageError(f"--policy {args.policy!r}: {e}") from None
    policy = _check_policy("--policy", spec, "sim2")
    env = _check_env(scenario, args.agents, "sim2", randomize=not args.nominal)
    _check_fits("--policy", args.policy, policy, env)
    return spec, policy, env


def cmd_evaluate(args) -> int:
    import json

    import numpy as np

    from fisher.eval.metrics import metrics
    from fisher.learn.evaluate import NormalisedReward, episode_outcomes, random_returns

    out = Path(args.out) if args.out else None
    if out is not None and (out.suffix != ".json" or not out.parent.is_dir()):
        raise UsageError(f"--out {args.out!r}: a .json file in an existing folder")
    scenario = _check_scenario(args.scenario)
    spec, policy, env = _check_learned_policy(args, scenario)
    expert = _check_policy("--expert", args.expert, "sim2")
    seeds = range(args.seed, args.seed + args.episodes)
    progress = not args.quiet
    cfg = env.config
    rand = random_returns(scenario, args.agents, cfg, seeds)
    ref_out = episode_outcomes(expert, scenario, args.agents, cfg, seeds, progress, f"expert {args.expert}", metrics)
    pol_out = episode_outcomes(policy, scenario, args.agents, cfg, seeds, progress, spec, metrics)
    try:
        ref = NormalisedReward(float(rand.mean()), float(np.mean([o["return"] for o in ref_out])))
    except ValueError as e:
        raise RunError(f"reference returns on seeds {seeds.start}..{seeds.stop - 1}: {e}") from None
    score = ref([o["return"] for o in pol_out])
    print(f"{spec} on {scenario.name}, N = {args.agents}, seeds {seeds.start}..{seeds.stop - 1} "
          f"({'nominal' if args.nominal else 'randomised'} layouts)")
    # E(min-d) and danger time beside the expert's: two of Table II's metrics (all six go to --out).
    print(f"{'seed':>8} {'steps':>11} {'ending':<16} {'return':>9} {'expert':>9} {'E(min-d)/m':>11} {'expert':>7} "
          f"{'danger/s':>9} {'expert':>7}")
    for o, e in zip(pol_out, ref_out):
        print(f"{o['seed']:>8} {o['steps']:>5}/{o['max_steps']:<5} {o['reason']:<16} {o['return']:>9.1f} "
              f"{e['return']:>9.1f} {o['min_distance_mean']:>11.2f} {e['min_distance_mean']:>7.2f} "
              f"{o['danger_time_s']:>9.2f} {e['danger_time_s']:>7.2f}")
    ends = [o["reason"] for o in pol_out]
    print(f"normalised reward {score:.3f} (return {np.mean([o['return'] for o in pol_out]):.1f}; random "
          f"{ref.random:.1f}, expert {ref.expert:.1f}); endings: "
          + ", ".join(f"{ends.count(e)} {e}" for e in sorted(set(ends))))
    if out is not None:
        from fisher.sim.record import atomic_write
        doc = {"policy": spec, "scenario": scenario.name, "n_agents": args.agents, "seeds": list(seeds),
               "randomize": not args.nominal, "expert": args.expert, "normalised_reward": score,
               "random_return": ref.random, "expert_return": ref.expert, "episodes": pol_out,
               "expert_episodes": ref_out}
        with atomic_write(out, "--out") as f:
            f.write((json.dumps(doc, indent=2) + "\n").encode())
        print(f"wrote {out}")
    return EXIT_OK


def cmd_collect(args) -> int:
    from fisher.data.dataset import record_dataset

    out = Path(args.out)
    if out.suffix != ".npz":
        raise UsageError(f"--out {args.out!r}: a dataset file ending in .npz")
    if not out.parent.is_dir():
        raise UsageError(f"--out {args.out!r}: the folder {str(out.parent)!r} does not exist")
    if out.exists():
        raise UsageError(f"--out {args.out!r} exists; choose a new file (datasets are not overwritten)")
    scenario = _check_scenario(args.scenario)
    spec, policy, env = _check_learned_policy(args, scenario)
    labels = None
    if args.label_with:  # DAgger: the policy drives, --label-with's actions are recorded
        from fisher.experts.dagger import Relabelled
        labeller = _check_policy("--label-with", args.label_with.strip(), "sim2")
        _check_fits("--label-with", args.label_with, labeller, env)
        # A demonstration-conditioned driver's demonstration goes with each episode: training reads z from it.
        conditioning = getattr(policy, "demo", None)
        try:
            policy = Relabelled(policy, labeller, conditioning)
        except ValueError as e:
            raise UsageError(f"--label-with {args.label_with.strip()!r}: {e}") from None
        spec, labels = f"{spec} labelled by {args.label_with.strip()}", "expert_action"
    seeds = range(args.seed, args.seed + args.episodes)
    try:
        # Rewritten after every episode, as fisher demos: an interrupt keeps the episodes done.
        ds = record_dataset(env, policy, seeds, scenario=scenario.name, expert=spec, randomize=not args.nominal,
                            path=out, progress=not args.quiet, check=_ended_badly, labels=labels)
    except (KeyboardInterrupt, RunError):
        _report_kept(out, None)
        raise
    ends = [r.termination_reason for r in ds.episodes]
    how = "deterministic actions" if labels is None else "recorded actions: the labeller's; applied ones in extras"
    print(f"wrote {out}: {len(ds.episodes)} episodes of {spec} ({how}), "
          f"{sum(r.n_steps for r in ds.episodes)} steps; endings: "
          + ", ".join(f"{ends.count(e)} {e}" for e in sorted(set(ends))))
    return EXIT_OK


def cmd_compare(args) -> int:
    from fisher.data.rollout import rollout
    from fisher.eval.metrics import METRIC_KEYS, aggregate, metrics, metrics_table
    from fisher.eval.plots import plot_trajectories
    from fisher.sim.record import atomic_write

    out = _check_out(args.out)
    scenario = _check_scenario(args.scenario)
    specs = [c.strip() for c in args.controllers]
    policies = [_check_policy("--controllers", c, "sim2") for c in specs]
    env = _check_env(scenario, args.agents, "sim2", randomize=args.randomize)
    for spec, policy in zip(specs, policies):
        _check_fits("--controllers", spec, policy, env)
    seeds = list(range(args.seed, args.seed + args.episodes))
    rows, firsts = {}, []
    _make_out(out)
    (out / "records").mkdir(exist_ok=True)
    labels = [_file_label(spec) for spec in specs]
    labels = [f"{lab}-{k}" if labels.count(lab) > 1 else lab for k, lab in enumerate(labels)]
    for spec, policy, label in zip(specs, policies, labels):
        per_ep = []
        for seed in seeds:
            rec = rollout(env, policy, seed=seed, progress=not args.quiet)
            _ended_badly(rec)
            rec.save(out / "records" / f"{label}_seed{seed}.npz")
            per_ep.append(metrics(rec))
            if seed == seeds[0]:
                firsts.append(rec)
                plot_trajectories(rec, path=out / f"trajectory_{label}.png")
        rows[spec] = aggregate(per_ep)
    header = ["controller"] + [k for key in METRIC_KEYS for k in (key, key + "_std")]
    lines = [",".join(header)] + [",".join([name] + [repr(float(agg[k])) for k in header[1:]])
                                  for name, agg in rows.items()]
    with atomic_write(out / "metrics.csv") as f:
        f.write(("\n".join(lines) + "\n").encode())
    plot_trajectories(firsts, labels=list(rows), path=out / "overlay.png")
    print(f"scenario {scenario.name}, N = {args.agents}, sim2, seeds {seeds[0]}..{seeds[-1]}")
    print(metrics_table(rows))
    print(f"wrote {out / 'metrics.csv'}, trajectory_<controller>.png, overlay.png, records/")
    return EXIT_OK


# What `fisher train` reads for each learner, besides _TRAIN_COMMON: any other option given is
# refused, so that no flag goes silently unused (e.g. --grad-penalty for dt).
_TRAIN_COMMON = ("scenario", "agents", "seed", "out", "eval_every", "eval_episodes", "checkpoint_every", "threads",
                 "nominal")
_ONLINE = ("episodes", "n_envs", "updates_per_step", "warmup_steps", "hidden")
_IMITATION = _ONLINE + ("demos", "grad_penalty", "disc_every", "critics", "bc_weight", "bc_steps")
TRAIN_OPTIONS = {
    "madac": _IMITATION, "maidac": _IMITATION,
    "sac-ctde": _ONLINE + ("reward_setting",),
    "gail-ppo": ("episodes", "n_envs", "hidden", "demos", "grad_penalty"),  # PPO: no warm-up, one update per iteration
    "cql": ("dataset", "steps", "hidden"), "dt": ("dataset", "steps"),
    "maigdt": ("dataset", "steps", "demo", "history_weight", "no_action_tokens", "init", "correction_weight"),
}
TRAIN_DEFAULTS = {"scenario": "1", "agents": 2, "episodes": 120, "seed": 0, "n_envs": 4, "updates_per_step": 2,
                  "warmup_steps": 2000, "eval_episodes": 5, "threads": 1, "hidden": 128,
                  "reward_setting": "cooperative", "bc_steps": 0}


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _check_train_options(args) -> None:
    """Refuse options the learner (or a resumed run) does not read, then fill in the defaults."""
    known = set(_TRAIN_COMMON).union(*TRAIN_OPTIONS.values())
    # "is not False" for the flags: 0.0 == False, and --bc-weight 0 is an option given.
    given = sorted((d for d in known if getattr(args, d) is not None and getattr(args, d) is not False), key=_flag)
    if args.resume:
        data = [d for d in ("demos", "dataset", "demo", "init") if d in TRAIN_OPTIONS[args.algorithm]]  # files, moved
        # Offline: a longer budget, and another checkpoint interval (it does not change the run).
        longer = ["steps", "checkpoint_every"] if "steps" in TRAIN_OPTIONS[args.algorithm] else []
        extra = [d for d in given if d not in data + longer]
        if extra:
            raise UsageError(f"{', '.join(map(_flag, extra))}: a resumed run keeps the settings it was started with "
                             f"(its config.json); give only --resume RUN [{' '.join(_flag(d) + ' FILE' for d in data)}"
                             f" if moved]{' [--steps TOTAL] [--checkpoint-every STEPS]' if longer else ''} [--quiet]")
    else:
        allowed = set(_TRAIN_COMMON) | set(TRAIN_OPTIONS[args.algorithm])
        extra = [d for d in given if d not in allowed]
        if extra:
            own = ", ".join(_flag(d) for d in TRAIN_OPTIONS[args.algorithm])
            raise UsageError(f"{', '.join(map(_flag, extra))}: not an option of {args.algorithm} (its own: {own}; "
                             "and the options every run takes)")
    for dest, value in TRAIN_DEFAULTS.items():
        if getattr(args, dest) is None:
            setattr(args, dest, value)


def _check_eval_checkpoint(args, eval_default: int, checkpoint_from: int) -> None:
    """--eval-every and --checkpoint-every: defaults, and checkpoints on evaluation points."""
    if args.eval_every is None:
        args.eval_every = eval_default
    if args.checkpoint_every is None:  # the first multiple of --eval-every from the default interval
        args.checkpoint_every = -(-checkpoint_from // args.eval_every) * args.eval_every
    elif args.checkpoint_every % args.eval_every:
        raise UsageError(f"--checkpoint-every ({args.checkpoint_every}) must be a multiple of --eval-every "
                         f"({args.eval_every}): checkpoints fall on evaluations")


def cmd_train(args) -> int:
    _check_train_options(args)
    if args.algorithm in OFFLINE_ALGORITHMS:
        return cmd_train_offline(args)
    if not args.resume:
        _check_eval_checkpoint(args, 10, 10)  # episodes
    from fisher.learn.evaluate import measure_reference
    from fisher.learn.train import (CHECKPOINT_FILE, TrainConfig, check_demos, default_learner_config, needs_demos,
                                    resume_info, train)

    if args.resume:
        run, meta = _check_resume(args, CHECKPOINT_FILE, resume_info)
        done, total = meta["counters"]["episodes"], meta["config"]["train"]["episodes"]
        print(f"resuming {run}: {done} of {total} episodes done")
        rows = train(None, None, args.demos, run, resume=True, progress=not args.quiet)
        return _report_training(rows, run)
    imitation = needs_demos(args.algorithm)
    if not args.out or (imitation and not args.demos):
        raise UsageError(f"a new {args.algorithm} run needs " + ("--demos DATASET and " if imitation else "")
                         + "--out RUN (or --resume RUN)")
    out = _check_out(args.out)
    if out.exists() and any(out.iterdir()):
        raise UsageError(f"--out {args.out!r} exists and is not empty; continue it with --resume {args.out}, "
                         "or choose a new folder")
    scenario = _check_scenario(args.scenario)
    from fisher.data.dataset import load_dataset
    try:
        demos = load_dataset(args.demos) if imitation else None
        cfg = TrainConfig(scenario=scenario.name, n_agents=args.agents, episodes=args.episodes, seed=args.seed,
                          n_envs=args.n_envs, warmup_steps=args.warmup_steps, updates_per_step=args.updates_per_step,
                          eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                          checkpoint_every=args.checkpoint_every, torch_threads=args.threads,
                          randomize=not args.nominal, bc_steps=args.bc_steps, reward_setting=args.reward_setting)
        learner = default_learner_config(args.algorithm, hidden=args.hidden)
        # _check_train_options let through only the options this learner's config has.
        for field, value in (("critics", args.critics), ("bc_weight", args.bc_weight),
                             ("disc_every", args.disc_every)):
            if value is not None:
                learner = dataclasses.replace(learner, **{field: value})
        if args.grad_penalty is not None:
            learner = dataclasses.replace(learner, disc=dataclasses.replace(learner.disc,
                                                                            gradient_penalty=args.grad_penalty))
    except (ValueError, OSError) as e:
        raise UsageError(f"{e}") from None
    if demos is not None:
        try:
            check_demos(demos, cfg)
        except ValueError as e:
            raise UsageError(f"--demos {args.demos!r}: {e}") from None
    expert_spec = demos.metadata["expert"] if demos is not None else "apf"
    expert_policy = _check_policy("the reference expert", expert_spec, "sim2")
    seeds = cfg.eval_seeds()
    whose = "demonstrations' expert" if demos is not None else "expert"
    print(f"reference returns on evaluation seeds {seeds.start}..{seeds.stop - 1}: random actions and the "
          f"{whose} ({expert_spec}) ...", flush=True)
    reference = measure_reference(expert_policy, scenario, args.agents, cfg.env_config(), seeds)
    print(f"  random {reference.random:.1f}, expert {reference.expert:.1f}")
    rows = train(learner, cfg, args.demos if imitation else None, out, reference=reference, progress=not args.quiet)
    return _report_training(rows, out)


def _check_resume(args, checkpoint_file: str, resume_info) -> tuple[Path, dict]:
    """The --resume folder and its checkpoint's metadata, or a UsageError."""
    if args.out:
        raise UsageError("--resume RUN continues RUN; do not give --out with it")
    run = Path(args.resume)
    if not (run / checkpoint_file).is_file():
        raise UsageError(f"--resume {args.resume!r}: no {checkpoint_file} in that folder")
    try:
        meta = resume_info(run)
    except ValueError as e:
        raise UsageError(f"--resume: {e}") from None
    if meta["algorithm"] != args.algorithm:
        raise UsageError(f"--resume {args.resume!r} is a {meta['algorithm']} run, not {args.algorithm}")
    return run, meta


def cmd_train_offline(args) -> int:
    """``fisher train cql|dt|maigdt --dataset FILE ...``: an offline learner on fixed datasets (learn.offline)."""
    from fisher.learn import offline

    if args.resume:
        run, meta = _check_resume(args, offline.CHECKPOINT_FILE, offline.resume_info)
        done, total = meta["counters"]["steps"], meta["config"]["offline"]["steps"]
        print(f"resuming {run}: {done} of {total} gradient steps done")
        moved = None  # --demo / --init on resume: the new places of the run's demonstration and initial model
        if args.algorithm == "maigdt" and (args.demo or args.init):
            stored = offline.config_from_json(meta["config"])[0]
            if args.demo and stored.demo is None:
                raise UsageError(f"--demo: the run in {args.resume!r} is conditioned on the first episode of a "
                                 "training dataset, not on a --demo file; it has no demonstration file to relocate")
            if args.init and stored.init is None:
                raise UsageError(f"--init: the run in {args.resume!r} started from a fresh model; it has no initial "
                                 "model file to relocate")
            moved = dataclasses.replace(stored, demo=args.demo or stored.demo, init=args.init or stored.init)
        try:  # a file not where the run says: bad input, before any work
            offline.resumed_learner(meta, moved, run)
        except ValueError as e:
            raise UsageError(f"--resume: {e}") from None
        if args.steps is not None:
            try:
                offline.check_extend_to(meta, args.steps)
            except ValueError as e:
                raise UsageError(f"--steps {args.steps} on --resume (the run's new total): {e}") from None
            print(f"  and on to {args.steps} gradient steps (was {total})")
        every = meta["config"]["offline"]["eval_every"]
        if args.checkpoint_every is not None and args.checkpoint_every % every:
            raise UsageError(f"--checkpoint-every ({args.checkpoint_every}) on --resume must be a multiple of the "
                             f"run's evaluation interval ({every} steps)")
        rows = offline.train_offline(moved, None, args.dataset, run, resume=True, progress=not args.quiet,
                                     extend_to=args.steps, checkpoint_every=args.checkpoint_every)
        return _report_offline(rows, run)
    if not args.out or not args.dataset:
        raise UsageError(f"a new {args.algorithm} run needs --dataset FILE (one or more) and --out RUN "
                         "(or --resume RUN)")
    _check_eval_checkpoint(args, 1000, 5000)  # gradient steps
    out = _check_out(args.out)
    if out.exists() and any(out.iterdir()):
        raise UsageError(f"--out {args.out!r} exists and is not empty; continue it with --resume {args.out}, "
                         "or choose a new folder")
    scenario = _check_scenario(args.scenario)
    from fisher.data.dataset import load_dataset
    try:
        cfg = offline.OfflineConfig(
            scenario=scenario.name, n_agents=args.agents, seed=args.seed, eval_episodes=args.eval_episodes,
            torch_threads=args.threads, randomize=not args.nominal, eval_every=args.eval_every,
            checkpoint_every=args.checkpoint_every, **({} if args.steps is None else {"steps": args.steps}))
        from fisher.learn.sac import SACConfig
        from fisher.learn.maigdt import MAIGDTConfig
        kw = {"cql": {"sac": SACConfig(hidden=args.hidden)},
              "maigdt": {"demo": args.demo, "init": args.init, "model": _maigdt_config(args, MAIGDTConfig),
                         "correction_weight": args.correction_weight or 1.0}
              }.get(args.algorithm, {})
        learner = offline.default_offline_config(args.algorithm, **kw)
    except ValueError as e:
        raise UsageError(f"{e}") from None
    datasets = []
    for path in args.dataset:
        try:
            datasets.append(load_dataset(path))
            offline.check_datasets(datasets[-1:], cfg)
        except (ValueError, OSError) as e:
            raise UsageError(f"--dataset {path!r}: {e}") from None
    if args.algorithm == "maigdt":  # which demonstration conditions evaluation (SPEC.md), before any work
        from fisher.learn.maigdt import conditioning_demonstration
        try:
            demo = load_dataset(args.demo) if args.demo else None
        except (ValueError, OSError) as e:
            raise UsageError(f"--demo {args.demo!r}: {e}") from None
        try:
            _, source = conditioning_demonstration(datasets, cfg.scenario, demo, args.demo)
        except ValueError as e:
            raise UsageError(f"{e}") from None
        print(f"evaluation conditioned on the first episode (seed {source['seed']}, {source['expert']}) of "
              f"{source['source']}")
        if args.init:
            from fisher.learn.maigdt import initial_model
            low, high = cfg.env_config().limits.box()
            try:
                initial_model(args.init, learner.model, args.agents, cfg.env_config().obs_dim(args.agents), low, high)
            except ValueError as e:
                raise UsageError(f"--init: {e}") from None
            print(f"starting from the model of {args.init} (fine-tuning; not in the paper)")
    expert_policy = _check_policy("the reference expert", "apf", "sim2")
    seeds = cfg.eval_seeds()
    print(f"reference returns on evaluation seeds {seeds.start}..{seeds.stop - 1}: random actions and the "
          "apf expert ...", flush=True)
    from fisher.learn.evaluate import measure_reference
    reference = measure_reference(expert_policy, scenario, args.agents, cfg.env_config(), seeds)
    print(f"  random {reference.random:.1f}, expert {reference.expert:.1f}")
    rows = offline.train_offline(learner, cfg, args.dataset, out, reference=reference, progress=not args.quiet)
    return _report_offline(rows, out)


def _report_offline(rows, out: Path) -> int:
    last = rows[-1]
    print(f"step {last['step']}: normalised reward {last['normalised_reward']:.3f} "
          f"(eval return {last['eval_return']:.1f}), {last['wall_s']:.0f} s of training")
    print(f"wrote {out / 'log.csv'}, curve.png, policy.safetensors, checkpoint.safetensors")
    return EXIT_OK


def cmd_reproduce(args) -> int:
    from fisher.experiments.backends import check_backend
    from fisher.experiments.folder import check_folder
    from fisher.experiments.reproduce import folder_settings, plan, reproduce

    if args.report:
        return _report(args)
    if args.figure in STAGE2:
        return _reproduce_stage2(args)
    if args.steps is not None:
        raise UsageError(f"--steps: an option of the stage-2 experiments (fig8, fig9, table2, table3); {args.figure}'s "
                         "budget is --episodes")
    for flag, given in (("--history-weight", args.history_weight is not None),
                        ("--no-action-tokens", args.no_action_tokens)):
        if given:
            raise UsageError(f"{flag}: MAIGDT's, an option of fig8, fig9, table2 and table3; {args.figure} "
                             "trains no MAIGDT")
    if given := (["--safety-filter"] if args.safety_filter else []) + list(_dagger_given(args)):
        raise UsageError(f"{given[0]}: an option of table2 and table3; {args.figure} has no FISHER rows")
    if args.shipped_sources:
        raise UsageError(f"--shipped-sources: an option of the stage-2 experiments (fig8, fig9, table2, table3, "
                         f"datasets); {args.figure} makes no datasets")
    out = _check_out(args.out)
    try:
        specs = plan(args.figure, args.quick, args.agents, args.seeds, args.episodes, args.bc_steps, args.algorithms,
                     args.bc_weight)
        check_backend(args.backend, args.workers, args.address)
        check_folder(out, folder_settings(args.quick, args.episodes, args.bc_steps, args.bc_weight))
    except ValueError as e:
        raise UsageError(f"{e}") from None
    print(f"{args.figure}: {len(specs)} runs on the {args.backend} backend"
          + (f" ({args.workers} workers)" if args.backend == "local" else "")
          + f"; run folders under {out / 'runs'} (an interrupted reproduction continues where it stopped)")
    _make_out(out)
    rows = reproduce(args.figure, out, args.quick, args.backend, args.workers, args.address, args.agents,
                     args.seeds, args.episodes, args.bc_steps, progress=not args.quiet, algorithms=args.algorithms,
                     bc_weight=args.bc_weight)
    finals: dict[tuple, list[float]] = {}
    for r in rows:
        finals.setdefault((r["algorithm"], r["n_agents"], r["n_demos"], r["seed"]), []).append(r["normalised_reward"])
    print("final normalised reward per run (algorithm, N, demonstrations, seed):")
    for (a, n, k, seed), values in sorted(finals.items()):
        print(f"  {a:9s} N={n} demos={k:2d} seed {seed}: {values[-1]:6.2f}")
    print(f"wrote {out / (args.figure + '.csv')}, {out / (args.figure + '.md')}, {out / (args.figure + '.png')}")
    return EXIT_OK


def _maigdt_config(args, config_cls):
    """MAIGDT's model config of ``fisher train maigdt``: the paper's with the options given, or, with
    --init, the initial model's (options given must restate its values: the run checks that they
    match; ValueError for an unreadable file)."""
    if not args.init:
        return config_cls(**_maigdt_options(args))
    from fisher.learn.maigdt import load_init
    stored = load_init(args.init, "--init").config
    given = {k: v for k, v in (("history_weight", args.history_weight),
                               ("action_tokens", False if args.no_action_tokens else None)) if v is not None}
    return dataclasses.replace(stored, **given)


def _maigdt_options(args) -> dict:
    """MAIGDT's added training options as keyword arguments (--history-weight unset means 0)."""
    return {"history_weight": args.history_weight or 0.0, "action_tokens": not args.no_action_tokens}


# table2's and table3's DAgger flags: (flag, argparse destination, plan's keyword); unset flags are left
# to plan's defaults (DaggerChain's).
_DAGGER_OPTIONS = (("--dagger", "dagger", "dagger"), ("--dagger-steps", "dagger_steps", "dagger_steps"),
                   ("--dagger-correction-weight", "dagger_correction_weight", "dagger_correction_weight"),
                   ("--dagger-label-separation", "dagger_label_separation", "dagger_label_separation_m"),
                   ("--dagger-labeller", "dagger_labeller", "dagger_labeller"),
                   ("--dagger-scenarios", "dagger_scenarios", "dagger_scenarios"),
                   ("--dagger-demos", "dagger_demos", "dagger_demos"))
_DAGGER_FLAGS = ", ".join(flag for flag, _, _ in _DAGGER_OPTIONS)


def _dagger_given(args) -> dict:
    """The DAgger flags given on the command line: {flag: value}."""
    return {flag: getattr(args, dest) for flag, dest, _ in _DAGGER_OPTIONS if getattr(args, dest) is not None}


def _stage2_options(args) -> dict:
    """The stage-2 experiments' options beyond the budgets, as keyword arguments."""
    dagger = {keyword: getattr(args, dest) for _, dest, keyword in _DAGGER_OPTIONS if getattr(args, dest) is not None}
    return dict(_maigdt_options(args), shipped_sources=args.shipped_sources, safety_filter=args.safety_filter,
                **dagger)


def _report(args) -> int:
    """fisher reproduce NAME --out DIR --report: the outputs of what is finished in DIR, no work."""
    from fisher.experiments.folder import STAMP_FILE, check_folder
    out = Path(args.out)
    if not (out / STAMP_FILE).is_file():
        raise UsageError(f"--out {args.out!r}: not an experiment folder (no {STAMP_FILE}); --report reads a folder "
                         "that fisher reproduce made")
    unread = [opt for opt, v in (("--agents", args.agents), ("--seeds", args.seeds), ("--algorithms", args.algorithms),
                                 ("--address", args.address)) if v is not None]
    unread += (["--backend"] if args.backend != "local" else []) + (["--workers"] if args.workers != 1 else [])
    if unread:
        raise UsageError(f"{', '.join(unread)}: not read with --report, which writes the outputs of every finished "
                         "run of the whole grid")
    stage2 = args.figure in STAGE2
    wrong = [opt for opt, v in ((("--episodes", args.episodes), ("--bc-steps", args.bc_steps or None)) if stage2
                                else (("--steps", args.steps), ("--history-weight", args.history_weight),
                                      ("--no-action-tokens", args.no_action_tokens or None),
                                      ("--shipped-sources", args.shipped_sources or None),
                                      ("--safety-filter", args.safety_filter or None),
                                      *_dagger_given(args).items()))
             if v is not None]
    if wrong:
        raise UsageError(f"{', '.join(wrong)}: not an option of {args.figure}")
    from fisher.experiments.reproduce import folder_settings, report
    from fisher.experiments.stage2 import plan, report_experiment
    try:  # the inputs' checks; a failure while writing is not the user's input
        check_folder(out, plan(args.figure, args.quick, bc_weight=args.bc_weight, steps=args.steps,
                               **_stage2_options(args)).folder_settings()
                     if stage2 else folder_settings(args.quick, args.episodes, args.bc_steps, args.bc_weight))
    except ValueError as e:
        raise UsageError(f"{e}") from None
    if stage2:
        done = report_experiment(args.figure, out, args.quick, bc_weight=args.bc_weight, steps=args.steps,
                                 **_stage2_options(args)) is not None
    else:
        done = bool(report(args.figure, out, args.quick, args.episodes, args.bc_steps, args.bc_weight))
    if not done:
        print(f"{args.figure}: nothing finished in {out} yet; nothing written")
        return EXIT_OK
    print((out / f"{args.figure}.md").read_text())
    print(f"wrote {out / (args.figure + '.csv')}, {out / (args.figure + '.md')}, {out / (args.figure + '.png')}")
    if stage2:
        _note_unshown_dagger(out, plan(args.figure, args.quick, bc_weight=args.bc_weight, steps=args.steps,
                                       **_stage2_options(args)))
    return EXIT_OK


def _note_unshown_dagger(out: Path, p) -> None:
    """Notes on stderr of the runs in OUT that the table just written leaves out."""
    from fisher.experiments.stage2 import unmatched_runs, unshown_dagger
    if other := unmatched_runs(out, p):
        print(f"note: {out / 'runs'} holds {len(other)} offline run(s) (e.g. {other[0]}) and none "
              f"of this table's: give the options they were made with (--history-weight, --no-action-tokens, "
              f"--dagger...) to show them", file=sys.stderr)
    if k := unshown_dagger(out, p):
        print(f"note: {out / 'runs'} also holds DAgger iterations of these models up to K = {k}, which this table "
              f"leaves out; --dagger {k}{p.chain.flags()} shows them", file=sys.stderr)


def _reproduce_stage2(args) -> int:
    from fisher.experiments.backends import check_backend
    from fisher.experiments.folder import check_folder
    from fisher.experiments.stage2 import check_dataset_sources, in_folder, plan, run_experiment

    out = _check_out(args.out)
    stage1_only = [opt for opt, v in (("--episodes", args.episodes), ("--bc-steps", args.bc_steps or None))
                   if v is not None]
    if stage1_only:
        takes = "--agents, --algorithms, --bc-weight, --shipped-sources" if args.figure == "datasets" else \
            "--agents, --seeds, --algorithms, --bc-weight, --steps, --history-weight, --no-action-tokens, " \
            "--shipped-sources" + (f", --safety-filter, {_DAGGER_FLAGS}" if args.figure in ("table2", "table3")
                                   else "")
        raise UsageError(f"{', '.join(stage1_only)}: options of fig6/fig7 only; {args.figure} takes --quick, "
                         f"{takes}, --backend, --workers, --address")
    try:
        p = plan(args.figure, args.quick, args.agents, args.seeds, args.bc_weight, args.algorithms, args.steps,
                 **_stage2_options(args))
        check_backend(args.backend, args.workers, args.address)
        check_folder(out, p.folder_settings())
        p = in_folder(p, out.resolve())
        check_dataset_sources(p, out.resolve())
    except ValueError as e:
        raise UsageError(f"{e}") from None
    print(f"{args.figure}: {len(p.sources)} source runs, {len(p.datasets)} datasets, {len(p.offline)} offline runs, "
          f"{len(p.evals)} evaluations on the {args.backend} backend"
          + (f" ({args.workers} workers)" if args.backend == "local" else "")
          + f"; under {out} (an interrupted experiment continues where it stopped)")
    _make_out(out)
    run_experiment(args.figure, out, args.quick, args.backend, args.workers, args.address, progress=not args.quiet,
                   agents=args.agents, seeds=args.seeds, bc_weight=args.bc_weight, algorithms=args.algorithms,
                   steps=args.steps, **_stage2_options(args))
    print((out / f"{args.figure}.md").read_text())
    print(f"wrote {out / (args.figure + '.csv')}, {out / (args.figure + '.md')}, {out / (args.figure + '.png')}")
    _note_unshown_dagger(out, p)
    return EXIT_OK


def cmd_pipeline(args) -> int:
    from fisher.eval.metrics import metrics_table
    from fisher.experiments.pipeline import PipelineConfig, run_pipeline

    out = _check_out(args.out)
    scenario = _check_scenario(args.scenario)
    if scenario.name not in ("1", "2", "3", "4", "5", "2-cw", "2-ccw"):
        raise UsageError(f"--scenario {args.scenario!r}: the pipeline trains on a demonstration scenario (1-5, "
                         "2-cw, 2-ccw); evaluate G1/G2 with fisher compare")
    cfg = PipelineConfig(scenario=scenario.name, n_agents=args.agents, seed=args.seed, quick=args.quick,
                         bc_steps=args.bc_steps, bc_weight=args.bc_weight)
    from fisher.experiments.folder import check_folder
    try:
        check_folder(out, cfg.folder_settings())
    except ValueError as e:
        raise UsageError(f"{e}") from None
    print(f"pipeline, scenario {scenario.name}, N = {args.agents}, seed {args.seed}{' (quick)' if args.quick else ''}: "
          f"{out} (an interrupted pipeline continues where it stopped)")
    _make_out(out)
    rows = run_pipeline(cfg, out, progress=not args.quiet)
    print(metrics_table(rows))
    print(f"wrote {out / 'metrics.csv'}, {out / 'overlay.png'}; stage folders madac/, maigdt/; datasets demos.npz, "
          "offline.npz")
    return EXIT_OK


def _report_training(rows, out: Path) -> int:
    last = rows[-1]
    print(f"episode {last['episode']}: normalised reward {last['normalised_reward']:.3f} "
          f"(eval return {last['eval_return']:.1f}), {last['wall_s']:.0f} s of training")
    print(f"wrote {out / 'log.csv'}, curve.png, policy.safetensors, checkpoint.safetensors")
    return EXIT_OK


# ------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fisher", description="Multi-AUV target tracking: simulators, experts, metrics")
    sub = p.add_subparsers(dest="command", required=True)
    scen_help = "1-5, G1, G2, 2-cw, 2-ccw, or a scenario JSON file"
    s = sub.add_parser("simulate", help="run one episode with a controller and write record, metrics and plots")
    s.add_argument("--scenario", default="1", help=scen_help)
    s.add_argument("--agents", type=_agents, default=2, help="number of AUVs (2 to 64)")
    s.add_argument("--sim", choices=SIMS, default="sim2")
    s.add_argument("--policy", default="pursuit", help="policy spec: pursuit, apf, mpc (NAME or NAME:ARGUMENT)")
    s.add_argument("--seed", type=_seed, default=0)
    s.add_argument("--out", required=True, help="output folder (created if its parent exists)")
    s.add_argument("--reward-setting", choices=REWARD_SETTINGS, default="cooperative")
    s.add_argument("--randomize", action="store_true", help="randomise the scenario (demonstration diversity)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)
    d = sub.add_parser("demos", help="record expert demonstrations (sim2) as a dataset")
    d.add_argument("--scenario", default="1", help=scen_help)
    d.add_argument("--agents", type=_agents, default=2)
    d.add_argument("--episodes", type=_episodes, default=10)
    d.add_argument("--expert", default="apf", help="policy spec of the expert: apf (sim2sim) or mpc")
    d.add_argument("--seed", type=_seed, default=0, help="first episode seed; episode k uses seed + k")
    d.add_argument("--tracker", choices=("lqr", "rl"), default="lqr",
                   help="sim2sim waypoint tracker of the apf expert: gain-scheduled LQR (default) or the RL (SAC) one")
    d.add_argument("--nominal", action="store_true", help="no randomisation (default: randomised for diversity)")
    d.add_argument("--action-noise", type=_action_noise, default=0.0, metavar="SIGMA",
                   help="DART demonstrations (not in the paper): the expert acts with Gaussian noise of SIGMA "
                        "(0-1) times each action's half range, and each visited state is recorded with the "
                        "expert's clean action (default 0: plain demonstrations)")
    d.add_argument("--out", required=True)
    d.add_argument("--quiet", action="store_true")
    d.set_defaults(func=cmd_demos)
    o = sub.add_parser("collect", help="record a trained policy's episodes as an offline dataset (stage 2)")
    o.add_argument("--policy", required=True, help="a training run folder, a policy file, or a spec (madac:RUN)")
    o.add_argument("--scenario", default="1", help=scen_help)
    o.add_argument("--agents", type=_agents, default=2)
    o.add_argument("--episodes", type=_episodes, default=10)
    o.add_argument("--seed", type=_seed, default=0, help="first episode seed; episode k uses seed + k")
    o.add_argument("--nominal", action="store_true", help="no randomisation (default: randomised for diversity)")
    o.add_argument("--label-with", metavar="SPEC",
                   help="DAgger (not in the paper): --policy drives and each visited state is recorded with this "
                        "controller's action (e.g. cbf:apf-feedback, the APF's field on each visited state, or "
                        "cbf:madac:pretrained; not apf, which in sim2 flies a sim1 plan of its own); the applied "
                        "actions go to the extras")
    o.add_argument("--out", required=True, help="the dataset file to write (.npz; refused if it exists)")
    o.add_argument("--quiet", action="store_true")
    o.set_defaults(func=cmd_collect)
    e = sub.add_parser("evaluate", help="normalised reward of a policy on held-out seeds, with how each episode "
                                        "ended (random and expert returns measured on the same seeds)")
    e.add_argument("--policy", required=True, help="a training run folder, a policy file, or a spec (madac:RUN)")
    e.add_argument("--scenario", default="1", help=scen_help)
    e.add_argument("--agents", type=_agents, default=2)
    e.add_argument("--episodes", type=_episodes, default=20)
    e.add_argument("--seed", type=_seed, default=200_000,
                   help="first episode seed, episode k uses seed + k (default 200000: apart from training's "
                        "evaluation seeds 100000+ and its episode seeds 1000000+)")
    e.add_argument("--expert", default="apf", help="the reference expert (default apf, as the demonstrations)")
    e.add_argument("--nominal", action="store_true", help="the nominal layout (default: randomised, as in training)")
    e.add_argument("--out", help="also write the result as JSON to this file")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=cmd_evaluate)
    m = sub.add_parser("compare", help="run several controllers in sim2 on the same seeds; Table II-style metrics")
    m.add_argument("--scenario", default="4", help=scen_help)
    m.add_argument("--agents", type=_agents, default=2)
    m.add_argument("--controllers", type=_controllers, default=["apf", "mpc", "pursuit"])
    m.add_argument("--episodes", type=_episodes, default=5)
    m.add_argument("--seed", type=_seed, default=0)
    m.add_argument("--randomize", action="store_true")
    m.add_argument("--out", required=True)
    m.add_argument("--quiet", action="store_true")
    m.set_defaults(func=cmd_compare)
    t = sub.add_parser("train", help="train a learner in sim2: online (MADAC, MAIDAC, SAC+CTDE, GAIL+PPO) "
                                     "or offline on datasets (CQL, DT, MAIGDT)")
    t.add_argument("algorithm", choices=TRAIN_ALGORITHMS + OFFLINE_ALGORITHMS,
                   help="madac, maidac, gail-ppo: imitation from --demos; sac-ctde: the env's --reward-setting; "
                        "cql, dt, maigdt: offline from --dataset")
    t.add_argument("--dataset", action="append", metavar="FILE",
                   help="offline learners: a dataset (fisher collect / fisher demos) with the run's N; repeatable")
    t.add_argument("--steps", type=_int_in("--steps", 1, 10 ** 9),
                   help="offline learners: gradient steps (default 20000; with --resume: the run's new total, to "
                        "train it for longer)")
    # Defaults of None: an option given is told from one left out (TRAIN_OPTIONS, TRAIN_DEFAULTS).
    t.add_argument("--scenario", help=scen_help + " (default 1)")
    t.add_argument("--agents", type=_agents, help="N (default 2)")
    t.add_argument("--demos", help="dataset written by `fisher demos` (same scenario and N)")
    t.add_argument("--demo", metavar="FILE",
                   help="maigdt: a `fisher demos` dataset of --scenario whose first episode conditions evaluation "
                        "(default: the first episode of the first --dataset of that scenario)")
    t.add_argument("--init", metavar="FILE",
                   help="maigdt: a MAIGDT policy file (a run's policy.safetensors) to start from and fine-tune "
                        "with its own config (--history-weight, --no-action-tokens must match it; not in the "
                        "paper; default: a fresh model)")
    t.add_argument("--history-weight", type=_float_in("--history-weight", 0.0, 1e6),
                   help="maigdt: weight of the action MSE at the context's earlier positions next to the current "
                        "step's (not in the paper; default 0)")
    t.add_argument("--no-action-tokens", action="store_true",
                   help="maigdt: a policy history of states only, no past actions (not in the paper)")
    t.add_argument("--correction-weight", type=_float_in("--correction-weight", 1.0, 1000.0), metavar="W",
                   help="maigdt: windows whose action label differs from the applied action (DAgger corrections) "
                        "are drawn W times as often as the others (not in the paper; default 1: uniform)")
    t.add_argument("--episodes", type=_episodes, help="training episodes (finished env episodes; default 120)")
    t.add_argument("--seed", type=_run_seed, help="default 0")
    t.add_argument("--out", help="new run folder (refused if it exists and is not empty)")
    t.add_argument("--resume", metavar="RUN", help="continue the run in this folder from its checkpoint, "
                                                   "with the settings it was started with")
    t.add_argument("--n-envs", type=_int_in("--n-envs", 1, 1025), help="episodes stepped in parallel (default 4)")
    t.add_argument("--updates-per-step", type=_int_in("--updates-per-step", 0, 65),
                   help="learner updates per batch step (update-to-data ratio = this / n-envs; default 2)")
    t.add_argument("--warmup-steps", type=_int_in("--warmup-steps", 0, 10 ** 7),
                   help="transitions of uniformly random actions first (default 2000)")
    t.add_argument("--eval-every", type=_int_in("--eval-every", 1, 10 ** 6),
                   help="episodes between evaluations (default 10; offline: gradient steps, default 1000)")
    t.add_argument("--eval-episodes", type=_int_in("--eval-episodes", 1, 1001),
                   help="evaluation layouts (default 5)")
    t.add_argument("--checkpoint-every", type=_int_in("--checkpoint-every", 1, 10 ** 6),
                   help="episodes between checkpoints, a multiple of --eval-every (default: the first multiple "
                        "from 10; offline: gradient steps, from 5000, and with --resume a new interval)")
    t.add_argument("--threads", type=_int_in("--threads", 1, 65), help="torch threads (default 1)")
    t.add_argument("--hidden", type=_int_in("--hidden", 8, 4097), help="hidden units of every MLP (default 128)")
    t.add_argument("--nominal", action="store_true", help="train on the nominal layout (default: randomised)")
    t.add_argument("--grad-penalty", type=_float_in("--grad-penalty", 0.0, 1e6),
                   help="discriminator gradient-penalty factor (default: the paper's 1.0)")
    t.add_argument("--disc-every", type=_int_in("--disc-every", 1, 1001),
                   help="madac/maidac: one discriminator step per this many SAC steps (default 1)")
    t.add_argument("--critics", choices=CRITICS,
                   help="madac/maidac: agent i's critics read its own (s_i, a_i) (default, as the paper) or the "
                        "team's (s, a) (not in the paper)")
    t.add_argument("--bc-weight", type=_float_in("--bc-weight", 0.0, 1e6),
                   help="madac/maidac: behaviour cloning in the actor's loss, weight x mean|Q| x MSE to the expert's "
                        "actions on expert states (TD3+BC's scaling; not in the paper; default 0)")
    t.add_argument("--reward-setting", choices=REWARD_SETTINGS,
                   help="sac-ctde: the environment's reward it learns from (default cooperative; evaluation always "
                        "uses cooperative)")
    t.add_argument("--bc-steps", type=_int_in("--bc-steps", 0, 10 ** 7),
                   help="madac/maidac: behaviour-cloning warm start of the actors, in gradient steps (not in the "
                        "paper; default 0)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=cmd_train)
    r = sub.add_parser("reproduce", help="run one of the paper's experiments (fig6, fig7, fig8, fig9, table2, "
                                         "table3) or build stage 2's datasets (datasets): runs, CSV, table and "
                                         "figure")
    r.add_argument("figure", choices=REPRODUCIBLE)
    r.add_argument("--out", required=True, help="experiment folder (runs/, demos/, datasets/, evals/, NAME.csv, "
                                                "NAME.md, NAME.png); an existing one is continued")
    r.add_argument("--quick", action="store_true", help="tiny networks, a couple of episodes (a smoke test)")
    r.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local processes (default) or Ray tasks (pip install -e '.[ray]')")
    r.add_argument("--workers", type=_int_in("--workers", 1, 257), default=1,
                   help="local worker processes (1: in this process)")
    r.add_argument("--address", help="Ray cluster address (ray backend; default: start a local Ray)")
    r.add_argument("--agents", type=_int_list("--agents"), help="only these N of the figure's grid, e.g. 2,4")
    r.add_argument("--algorithms", type=lambda v: [a.strip() for a in v.split(",") if a.strip()],
                   help="only these algorithms of the grid, e.g. maidac,gail-ppo")
    r.add_argument("--seeds", type=_int_list("--seeds"),
                   help="only these training seeds of the grid, e.g. 0,1 (not datasets: its source runs are seed 0)")
    r.add_argument("--episodes", type=_int_in("--episodes", 1, 100001), help="fig6, fig7: training episodes per run "
                                                                              "(default: 120; quick: 2)")
    r.add_argument("--steps", type=_int_in("--steps", 1, 10 ** 8),
                   help="stage 2: gradient steps of every offline run (default: 20000; quick: 40; datasets "
                        "trains none and only takes the folder's value)")
    r.add_argument("--bc-steps", type=_int_in("--bc-steps", 0, 10 ** 7), default=0,
                   help="fig6, fig7: behaviour-cloning warm start for madac/maidac (not in the paper; default 0)")
    r.add_argument("--bc-weight", type=_float_in("--bc-weight", 0.0, 1e6), default=0.0,
                   help="the BC term in madac/maidac's actor loss (fisher train --bc-weight; stage 2: the MADAC runs "
                        "that make the expert datasets; not in the paper; default 0)")
    r.add_argument("--history-weight", type=_float_in("--history-weight", 0.0, 1e6),
                   help="stage 2: MAIGDT's history term (fisher train maigdt --history-weight; not in the paper; "
                        "default 0). Its runs carry it in their names and share OUT's source runs and datasets")
    r.add_argument("--no-action-tokens", action="store_true",
                   help="stage 2: MAIGDT without past actions in its history (fisher train maigdt "
                        "--no-action-tokens; not in the paper); named and shared like --history-weight")
    r.add_argument("--shipped-sources", action="store_true",
                   help="stage 2: record each dataset with the shipped policy of its source (fisher/learn/pretrained: "
                        "MADAC for the expert datasets, SAC+CTDE cooperative for the sub-optimal ones) where its "
                        "scenario and N ship one, instead of training that source run; the others train as usual "
                        "(the shipped MADAC ones are BC-term runs: give --bc-weight 0.4 for the same recipe). "
                        "Stamped on OUT")
    r.add_argument("--safety-filter", action="store_true",
                   help="table2, table3: every FISHER evaluation again with its actions through the CBF safety "
                        "filter (policy cbf:SPEC: keeps each AUV 8.5 m from every obstacle's surface; not in the "
                        "paper), as rows 'FISHER + CBF filter'")
    r.add_argument("--dagger", type=_int_in("--dagger", 0, MAX_DAGGER + 1), metavar="K",
                   help=f"table2, table3: K DAgger iterations of each FISHER model (0-{MAX_DAGGER}; not in the "
                        f"paper): the model drives {DAGGER_EPISODES} scenario-4 layouts (quick: "
                        f"{DAGGER_EPISODES_QUICK}), each state labelled with its own action through the CBF filter, "
                        "and is trained afresh on all the data (or fine-tuned: --dagger-steps); the last as rows "
                        "'FISHER + DAgger (K = K)'")
    r.add_argument("--dagger-steps", type=_int_in("--dagger-steps", 1, 10 ** 8 + 1), metavar="S",
                   help="table2, table3, with --dagger: each DAgger iteration starts from the previous model and is "
                        "fine-tuned for S gradient steps instead of trained afresh for --steps (not in the paper); "
                        "rows 'FISHER + DAgger (K = K, fine-tuned S steps)'")
    r.add_argument("--dagger-correction-weight", type=_float_in("--dagger-correction-weight", 1.0, 1000.0),
                   metavar="W",
                   help="table2, table3, with --dagger: the DAgger iterations' training windows whose label the CBF "
                        "filter changed are drawn W times as often as the others (default 1: uniform; not in the "
                        "paper); rows 'FISHER + DAgger (K = K, ..., corrections x W)'")
    r.add_argument("--dagger-label-separation", type=_float_in("--dagger-label-separation", 1.0, 30.0),
                   metavar="D",
                   help="table2, table3, with --dagger: the CBF filter that labels the DAgger iterations' states "
                        "keeps the AUVs' look-ahead points D m apart (default 3, the filter's; not in the paper; "
                        "the MPC expert keeps 8.5 m); rows 'FISHER + DAgger (K = K, ..., labels keep D m apart)'")
    r.add_argument("--dagger-labeller", choices=tuple(DAGGER_LABELLERS), default=None,
                   help="table2, table3, with --dagger: whose action, through the CBF filter, labels the DAgger "
                        "iterations' states: self (default: the driving model's own) or apf-feedback (the APF's "
                        "field computed on each visited state: tracking labels too; not in the paper); rows "
                        "'FISHER + DAgger (K = K, ..., labelled by apf-feedback)'")
    r.add_argument("--dagger-scenarios", type=_scenario_list("--dagger-scenarios"), metavar="LIST",
                   help="table2, table3, with --dagger: the DAgger iterations' layouts spread over these training "
                        "scenarios, e.g. 1,2,3,4,5 (default: scenario 4's alone; not in the paper), each episode "
                        "conditioned on its scenario's first APF demonstration; rows 'FISHER + DAgger (K = K, ..., "
                        "on layouts of scenarios 1+2+3+4+5)'")
    r.add_argument("--dagger-demos", type=_scenario_list("--dagger-demos"), metavar="LIST",
                   help="table2, table3, with --dagger: the DAgger iterations' driving model reads the first APF "
                        "demonstration of these training scenarios, e.g. 1,2,3,5, each layout's episodes shared out "
                        "over them (default: the demonstration of the layout's own scenario; not in the paper): "
                        "Table III's models read demonstrations of other maps; rows 'FISHER + DAgger (K = K, ..., "
                        "reading demonstrations of scenarios 1+2+3+5)'")
    r.add_argument("--report", action="store_true",
                   help="only write NAME.csv/.md/.png from what is finished in OUT (runs, evaluations, datasets) of "
                        "an experiment folder, perhaps still being run by another process; trains nothing")
    r.add_argument("--quiet", action="store_true")
    r.set_defaults(func=cmd_reproduce)
    q = sub.add_parser("pipeline", help="FISHER end to end: demos -> MADAC -> offline dataset -> MAIGDT -> evaluation")
    q.add_argument("--scenario", default="1", help="1-5, 2-cw, 2-ccw")
    q.add_argument("--agents", type=_agents, default=2)
    q.add_argument("--seed", type=_run_seed, default=0)
    q.add_argument("--out", required=True, help="pipeline folder (an existing one is continued)")
    q.add_argument("--quick", action="store_true", help="tiny budgets at every stage (minutes)")
    q.add_argument("--bc-steps", type=_int_in("--bc-steps", 0, 10 ** 7), default=0,
                   help="behaviour-cloning warm start of MADAC's actors (not in the paper; default 0)")
    q.add_argument("--bc-weight", type=_float_in("--bc-weight", 0.0, 1e6), default=0.0,
                   help="the BC term in MADAC's actor loss (fisher train --bc-weight; not in the paper; default 0)")
    q.add_argument("--quiet", action="store_true")
    q.set_defaults(func=cmd_pipeline)
    c = sub.add_parser("scenarios", help="list the built-in scenarios")
    c.add_argument("--plot", help="also draw every scenario into this figure (.png, .pdf or .svg)")
    c.set_defaults(func=cmd_scenarios)
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)  # argparse exits with 2 on bad arguments
        return args.func(args)
    except UsageError as e:
        print(f"fisher: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fisher: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (RunError, ValueError, OSError, RuntimeError) as e:
        # Inputs were checked; what goes wrong now is a failure of the run, not of the input.
        print(f"fisher: failed: {e}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
