"""The paper's stage-1 figures as commands: ``fisher reproduce fig6`` and ``fig7``.

fig6: MADAC vs MAIDAC vs GAIL+PPO in scenario 1 for N = 2, 3, 4 on 3 seeds
(normalised-reward curves, mean +- std over seeds).  fig7: MADAC at N = 4
with 10, 4, 2 and 1 demonstrations.  Every run is an ordinary ``fisher
train`` run folder under ``OUT/runs/`` (log, curve, checkpoints), so an
interrupted reproduction continues where it stopped: a finished run is read
back, an unfinished one resumed from its checkpoint.  The runs are
independent and execute on a backend of :mod:`fisher.experiments.backends`.

Shared inputs are made once, before the runs start, by this process: the
demonstrations (APF through sim2sim on randomised layouts, seeds 0..9; fig7's
smaller sets are the first k episodes of the same file) and the reference
returns of the normalised reward per (scenario, N), kept in
``OUT/references.json``.

Outputs (:mod:`fisher.experiments.stage1_outputs`): ``OUT/NAME.csv`` (one row
per evaluation of every run: figure, algorithm, scenario, n_agents, seed,
n_demos, episode, env_steps, wall_s, normalised_reward, eval_return),
``OUT/NAME.md`` and ``OUT/NAME.png``, from every finished run of the figure's
grid in ``OUT``.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from fisher.experiments.backends import check_backend, map_runs
from fisher.experiments.folder import stamp_folder
from fisher.experiments.names import FIGURES

CSV_FIELDS = ("figure", "algorithm", "scenario", "n_agents", "seed", "n_demos", "episode", "env_steps", "wall_s",
              "normalised_reward", "eval_return")
FULL_DEMOS = 10  # demonstrations per scenario (Table I)


@dataclass(frozen=True)
class RunSpec:
    """One training run of a reproduction."""

    figure: str
    algorithm: str
    scenario: str
    n_agents: int
    seed: int
    n_demos: int
    quick: bool
    episodes: int
    bc_steps: int = 0
    reward_setting: str = "cooperative"  # what sac-ctde learns from
    bc_weight: float = 0.0  # madac/maidac: the BC term in the actor's loss (not in the paper)

    @property
    def name(self) -> str:
        setting = f"_{self.reward_setting}" if self.algorithm == "sac-ctde" else ""
        base = f"{self.algorithm}{setting}_s{self.scenario}_n{self.n_agents}_seed{self.seed}"
        base += f"_bcw{self.bc_weight:g}" if self.bc_weight else ""
        # A run on all the demonstrations has the same name in every figure, so fig7's 10-demonstration
        # run is fig6's MADAC run of the same N and seed when both share an OUT folder.
        return base + (f"_demos{self.n_demos}" if self.n_demos and self.n_demos != full_demos(self.quick) else "")


def full_demos(quick: bool) -> int:
    """Demonstrations per scenario of a run on all of them: Table I's 10 (quick: 2)."""
    return 2 if quick else FULL_DEMOS


def budget(quick: bool, episodes: int | None = None) -> int:
    """Training episodes of every run: ``episodes``, or 2 (quick) or 120 (the paper's)."""
    return episodes or (2 if quick else 120)


def folder_settings(quick: bool, episodes: int | None = None, bc_steps: int = 0, bc_weight: float = 0.0,
                    offline_steps: int | None = None) -> dict:
    """What decides the runs in an experiment folder (:mod:`fisher.experiments.folder`);
    ``offline_steps``: a stage-2 budget other than the default (None: the default, not stamped)."""
    settings = {"quick": bool(quick), "episodes": budget(quick, episodes), "bc_steps": int(bc_steps),
                "bc_weight": float(bc_weight)}
    if offline_steps is not None:
        settings["offline_steps"] = int(offline_steps)
    return settings


def check_bc_weight(bc_weight) -> float:
    """The BC term's weight of madac/maidac runs: a float >= 0 (ValueError otherwise)."""
    if isinstance(bc_weight, bool) or not isinstance(bc_weight, (int, float)) or not 0.0 <= bc_weight < 1e6:
        raise ValueError(f"bc_weight must be a number in [0, 1e6), got {bc_weight!r}")
    return float(bc_weight)


def plan(figure: str, quick: bool = False, agents=None, seeds=None, episodes: int | None = None,
         bc_steps: int = 0, algorithms=None, bc_weight: float = 0.0) -> list[RunSpec]:
    """The runs of ``figure``; ``agents``/``seeds``/``algorithms`` restrict the grid, ``episodes``
    overrides the budget; ``bc_steps``, ``bc_weight``: madac's and maidac's warm start and BC term."""
    bc_weight = check_bc_weight(bc_weight)
    if figure not in FIGURES:
        raise ValueError(f"figure must be one of {FIGURES}, got {figure!r}")
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    n_episodes = budget(quick, episodes)
    if figure == "fig6":
        grid_n, grid_s = ((2,), (0, 1)) if quick else ((2, 3, 4), (0, 1, 2))
        cells = [(a, n, s, full_demos(quick)) for n in grid_n for a in ("madac", "maidac", "gail-ppo")
                 for s in grid_s]
    else:
        grid_n, grid_s = ((2,), (0,)) if quick else ((4,), (0,))
        cells = [("madac", n, s, k) for n in grid_n for s in grid_s for k in ((2, 1) if quick else (10, 4, 2, 1))]
    grid_a = sorted({c[0] for c in cells})
    for name, chosen, grid in (("agents", agents, grid_n), ("seeds", seeds, grid_s),
                               ("algorithms", algorithms, grid_a)):
        if chosen is not None and not set(chosen) <= set(grid):
            raise ValueError(f"{name} must be a subset of {list(grid)} for {figure}"
                             f"{' --quick' if quick else ''}, got {sorted(chosen)}")
    imitation = ("madac", "maidac")
    return [RunSpec(figure, a, "1", n, s, k, quick, n_episodes, bc_steps if a in imitation else 0,
                    bc_weight=bc_weight if a in imitation else 0.0)
            for a, n, s, k in cells if (agents is None or n in agents) and (seeds is None or s in seeds)
            and (algorithms is None or a in algorithms)]


def _configs(spec: RunSpec):
    from fisher.learn.gail_ppo import GAILPPOConfig
    from fisher.learn.train import TrainConfig, default_learner_config

    def with_bc(learner):
        return dataclasses.replace(learner, bc_weight=spec.bc_weight) if spec.bc_weight else learner
    if not spec.quick:
        return (with_bc(default_learner_config(spec.algorithm)),
                TrainConfig(scenario=spec.scenario, n_agents=spec.n_agents, episodes=spec.episodes, seed=spec.seed,
                            bc_steps=spec.bc_steps, reward_setting=spec.reward_setting))
    # Quick: tiny networks and a couple of episodes, to exercise every path in seconds.
    learner = default_learner_config(spec.algorithm, hidden=16)
    if isinstance(learner, GAILPPOConfig):
        learner = dataclasses.replace(learner, ppo=dataclasses.replace(learner.ppo, rollout_steps=64, epochs=2),
                                      disc_steps_per_iteration=2, disc_batch_size=64)
    else:
        learner = with_bc(dataclasses.replace(learner, sac=dataclasses.replace(learner.sac, batch_size=32)))
    cfg = TrainConfig(scenario=spec.scenario, n_agents=spec.n_agents, episodes=spec.episodes, seed=spec.seed,
                      n_envs=2, warmup_steps=100, updates_per_step=1, eval_every=1, eval_episodes=1,
                      checkpoint_every=1, bc_steps=min(spec.bc_steps, 50), reward_setting=spec.reward_setting)
    return learner, cfg


def run_one(spec_doc: dict, run_dir: str, demos_path: str | None, reference: dict) -> list[dict]:
    """Train (or resume, or read back) one run; returns its evaluation rows with the spec's fields."""
    from fisher.learn.evaluate import NormalisedReward
    from fisher.learn.train import train_to_end
    from fisher.experiments.locks import task_lock
    spec = RunSpec(**spec_doc)
    learner, cfg = _configs(spec)
    with task_lock(run_dir):
        rows = train_to_end(learner, cfg, demos_path, run_dir, NormalisedReward(**reference))
    return _csv_rows(spec, rows)


def _csv_rows(spec: RunSpec, rows: list[dict]) -> list[dict]:
    """A run's log rows as rows of the figure's CSV: the spec's fields, then the log's."""
    keep = {k: getattr(spec, k) for k in ("figure", "algorithm", "scenario", "n_agents", "seed", "n_demos")}
    return [dict(keep, **{k: r[k] for k in CSV_FIELDS if k in r}) for r in rows]


def _demos(out: Path, scenario: str, n_agents: int, n_demos: int, total: int) -> Path:
    """The demonstrations file with the first ``n_demos`` of ``total`` APF episodes (seeds 0, 1, ...;
    made if missing or incomplete: an interrupted recording leaves a valid file of fewer episodes)."""
    from fisher.data.dataset import holds_episodes, load_dataset, make_dataset, record_dataset, save_dataset
    from fisher.experiments.locks import task_lock
    from fisher.policies import make_policy
    from fisher.sim.env import make_env
    folder = out / "demos"
    folder.mkdir(parents=True, exist_ok=True)
    full = folder / f"demos_{scenario}_n{n_agents}_apf_{total}.npz"
    part = folder / f"demos_{scenario}_n{n_agents}_apf_{total}_first{n_demos}.npz"
    which = {"scenario": scenario, "n_agents": n_agents, "expert": "apf"}
    with task_lock(full):
        if not holds_episodes(full, total, seeds=range(total), **which):
            env = make_env(scenario, n_agents, sim="sim2", randomize=True)
            record_dataset(env, make_policy("apf"), range(total), scenario=scenario, expert="apf", randomize=True,
                           path=full, progress=False)
            part.unlink(missing_ok=True)  # cut from an older recording
        if n_demos == total:
            return full
        if not holds_episodes(part, n_demos, seeds=range(n_demos), **which):
            ds = load_dataset(full)
            save_dataset(make_dataset(ds.episodes[:n_demos], scenario=scenario, expert="apf", randomize=True), part)
    return part


def _reference(out: Path, spec: RunSpec) -> dict:
    """Random and expert returns for the spec's (scenario, N, evaluation seeds), measured once and cached."""
    from fisher.learn.evaluate import measure_reference
    from fisher.policies import make_policy
    from fisher.sim.record import atomic_write
    _, cfg = _configs(spec)
    key = f"scenario {spec.scenario}, N = {spec.n_agents}, seeds {cfg.eval_seed}+{cfg.eval_episodes}"
    from fisher.experiments.locks import task_lock
    path = out / "references.json"
    with task_lock(path):  # read, measure, write: another process's new keys are not lost
        refs = json.loads(path.read_text()) if path.is_file() else {}
        if key not in refs:
            ref = measure_reference(make_policy("apf"), spec.scenario, spec.n_agents, cfg.env_config(),
                                    cfg.eval_seeds())
            refs[key] = dataclasses.asdict(ref)
            with atomic_write(path) as f:
                f.write((json.dumps(refs, indent=2) + "\n").encode())
    return refs[key]


def reproduce(figure: str, out, quick: bool = False, backend: str = "local", workers: int = 1,
              address: str | None = None, agents=None, seeds=None, episodes: int | None = None, bc_steps: int = 0,
              progress: bool = True, algorithms=None, bc_weight: float = 0.0) -> list[dict]:
    """Run (or continue) a reproduction in folder ``out``; writes ``NAME.csv``, ``NAME.md`` and ``NAME.png``
    and returns their rows: this call's runs and every other finished run of the figure's grid in ``out``."""
    specs = plan(figure, quick, agents, seeds, episodes, bc_steps, algorithms, bc_weight)
    check_backend(backend, workers, address)
    out = Path(out).resolve()  # the paths stored in run configs do not depend on how OUT was typed
    out.mkdir(exist_ok=True)
    stamp_folder(out, folder_settings(quick, episodes, bc_steps, bc_weight))
    (out / "runs").mkdir(exist_ok=True)
    tasks = []
    for spec in tqdm(specs, desc="demonstrations and references", disable=not progress, leave=False):
        demos = None
        if spec.algorithm != "sac-ctde":
            total = max(s.n_demos for s in specs if (s.scenario, s.n_agents) == (spec.scenario, spec.n_agents))
            demos = str(_demos(out, spec.scenario, spec.n_agents, spec.n_demos, total))
        tasks.append((dataclasses.asdict(spec), str(out / "runs" / spec.name), demos, _reference(out, spec)))
    results: list[list[dict] | None] = [None] * len(tasks)
    bar = tqdm(total=len(tasks), desc=f"{figure} runs ({backend})", unit="run", disable=not progress)
    for k, rows in map_runs(run_one, tasks, backend, workers, address):
        results[k] = rows
        bar.update(1)
    bar.close()
    rows = [r for res in results for r in res] + finished_elsewhere(out, figure, quick, episodes, bc_steps, bc_weight,
                                                                    {s.name for s in specs})
    from fisher.experiments import stage1_outputs
    stage1_outputs.write(figure, out, rows, quick)
    return rows


def report(figure: str, out, quick: bool = False, episodes: int | None = None, bc_steps: int = 0,
           bc_weight: float = 0.0) -> list[dict]:
    """Write ``NAME.csv``, ``NAME.md`` and ``NAME.png`` from the runs of the figure's grid finished in
    ``out`` (an experiment folder of these settings) and return their rows; trains nothing, and
    writes nothing where no run has finished."""
    plan(figure, quick, episodes=episodes, bc_steps=bc_steps, bc_weight=bc_weight)  # the arguments' checks
    out = Path(out).resolve()
    rows = finished_elsewhere(out, figure, quick, episodes, bc_steps, bc_weight, done=set())
    if rows:
        from fisher.experiments import stage1_outputs
        stage1_outputs.write(figure, out, rows, quick)
    return rows


def finished_elsewhere(out: Path, figure: str, quick: bool, episodes, bc_steps: int, bc_weight: float,
                       done: set[str]) -> list[dict]:
    """The rows of the finished runs of the figure's full grid that are not in ``done``: a call for
    part of the grid (``--agents``, ``--seeds``, ``--algorithms``), or one sharing the folder with
    another process, writes the figure of every run finished so far."""
    from fisher.learn.train import finished_rows
    rows = []
    for spec in plan(figure, quick, None, None, episodes, bc_steps, None, bc_weight):
        if spec.name in done:
            continue
        if (found := finished_rows(out / "runs" / spec.name, *_configs(spec))) is not None:
            rows += _csv_rows(spec, found)
    return rows
