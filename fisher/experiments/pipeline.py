"""FISHER end to end: demonstrations -> MADAC -> offline dataset -> MAIGDT -> evaluation.

``fisher pipeline --scenario 1 --agents 2 --out RUN`` runs the stages in
order, each into its own part of RUN:

1. ``demos.npz``: the sim2sim APF expert on randomised layouts (seeds 0..);
2. ``madac/``: stage 1, MADAC from those demonstrations (a ``fisher train`` run folder);
3. ``offline.npz``: the trained MADAC policy's episodes (deterministic actions,
   randomised layouts, seeds from 300000), the "expert" dataset of stage 2;
4. ``maigdt/``: stage 2, MAIGDT on that dataset, conditioned at evaluation on
   the first demonstration of ``demos.npz`` (a ``fisher train maigdt`` run folder);
5. ``metrics.csv``, ``overlay.png``: the six metrics of APF, MPC, MADAC and
   MAIGDT on the same evaluation seeds (from 400000), as ``fisher compare``.

Resumable stage by stage: a finished stage (its file complete, its run at
its budget) is not redone; an interrupted training stage resumes from its
checkpoint; an interrupted recording is recorded again.  The reference
returns of the normalised reward are measured once (``reference.json``).
The folder is stamped with the config (``experiment.json``): a call with
another one (e.g. the full budgets on a ``--quick`` folder) is refused.
"""
from __future__ import annotations

import csv
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from fisher.experiments.folder import stamp_folder
from fisher.experiments.reproduce import RunSpec, run_one

STAGES = ("demos", "madac", "collect", "maigdt", "evaluate")


@dataclass(frozen=True)
class PipelineConfig:
    """Budgets of the stages; ``quick`` shrinks every one of them (tiny networks, a few episodes)."""

    scenario: str = "1"
    n_agents: int = 2
    seed: int = 0
    quick: bool = False
    bc_steps: int = 0  # MADAC's behaviour-cloning warm start (not in the paper)
    bc_weight: float = 0.0  # MADAC's BC term in the actor's loss (not in the paper)

    def folder_settings(self) -> dict:
        """What decides every stage's output (:mod:`fisher.experiments.folder`)."""
        return {"pipeline": dataclasses.asdict(self)}

    @property
    def n_demos(self) -> int:
        return 2 if self.quick else 10

    @property
    def madac_episodes(self) -> int:
        return 3 if self.quick else 120

    @property
    def collect_episodes(self) -> int:
        return 2 if self.quick else 10

    @property
    def maigdt_steps(self) -> int:
        return 100 if self.quick else 20_000

    @property
    def eval_episodes(self) -> int:
        return 1 if self.quick else 3


def _record(path: Path, policy, spec: str, cfg: PipelineConfig, first_seed: int, episodes: int) -> None:
    from fisher.data.dataset import holds_episodes, record_dataset
    from fisher.policies import one_inference_thread
    from fisher.sim.env import make_env
    seeds = range(first_seed, first_seed + episodes)
    if holds_episodes(path, episodes, seeds=seeds, scenario=cfg.scenario, n_agents=cfg.n_agents, expert=spec):
        return
    one_inference_thread()
    env = make_env(cfg.scenario, cfg.n_agents, sim="sim2", randomize=True)
    record_dataset(env, policy, seeds, scenario=cfg.scenario, expert=spec, randomize=True, path=path, progress=False)


def _reference(out: Path, cfg: PipelineConfig, seeds) -> dict:
    from fisher.learn.evaluate import measure_reference
    from fisher.learn.train import TrainConfig
    from fisher.policies import make_policy
    from fisher.sim.record import atomic_write
    path = out / "reference.json"
    if not path.is_file():
        env_cfg = TrainConfig(scenario=cfg.scenario, n_agents=cfg.n_agents).env_config()
        ref = measure_reference(make_policy("apf"), cfg.scenario, cfg.n_agents, env_cfg, seeds)
        with atomic_write(path) as f:
            f.write((json.dumps(dataclasses.asdict(ref), indent=2) + "\n").encode())
    return json.loads(path.read_text())


def _maigdt(out: Path, cfg: PipelineConfig, reference: dict) -> None:
    from fisher.learn.evaluate import NormalisedReward
    from fisher.learn.maigdt import MAIGDTConfig, MAIGDTOfflineConfig
    from fisher.learn.offline import OfflineConfig, train_offline_to_end
    model = MAIGDTConfig(embed=32, layers=1, context=8) if cfg.quick else MAIGDTConfig()
    learner = MAIGDTOfflineConfig(model=model, demo=str(out / "demos.npz"))
    every = 50 if cfg.quick else 1000
    offline = OfflineConfig(scenario=cfg.scenario, n_agents=cfg.n_agents, steps=cfg.maigdt_steps, seed=cfg.seed,
                            eval_every=every, checkpoint_every=every, eval_episodes=1 if cfg.quick else 5)
    train_offline_to_end(learner, offline, [out / "offline.npz"], out / "maigdt", NormalisedReward(**reference))


def _evaluate(out: Path, cfg: PipelineConfig) -> dict[str, dict[str, float]]:
    from fisher.data.rollout import rollout
    from fisher.eval.metrics import METRIC_KEYS, aggregate, metrics
    from fisher.eval.plots import plot_trajectories
    from fisher.learn.runfiles import write_log
    from fisher.policies import make_policy, one_inference_thread
    from fisher.sim.env import make_env
    env = make_env(cfg.scenario, cfg.n_agents, sim="sim2", randomize=True)
    path = out / "metrics.csv"
    if path.is_file():  # finished: read back
        with open(path, newline="") as f:
            return {r.pop("controller"): {k: float(v) for k, v in r.items()} for r in csv.DictReader(f)}
    specs = {"APF": "apf", "MPC": "mpc", "MADAC": f"madac:{out / 'madac'}",
             "FISHER (MAIGDT)": f"maigdt:{out / 'maigdt'}"}
    rows, firsts = {}, []
    for label, spec in specs.items():
        policy = make_policy(spec)
        one_inference_thread()
        recs = [rollout(env, policy, seed=400_000 + k) for k in range(cfg.eval_episodes)]
        rows[label] = dict(aggregate([metrics(r) for r in recs]),
                           full_episodes=sum(r.termination_reason == "time_limit" for r in recs))
        firsts.append(recs[0])
    header = ("controller",) + tuple(k for key in METRIC_KEYS for k in (key, key + "_std")) + ("full_episodes",)
    plot_trajectories(firsts, labels=list(rows), path=out / "overlay.png")
    write_log([dict(controller=name, **{k: float(agg[k]) for k in header[1:]}) for name, agg in rows.items()],
              path, header)
    return rows


def run_pipeline(cfg: PipelineConfig, out, progress: bool = True) -> dict[str, dict[str, float]]:
    """Run (or continue) the pipeline in folder ``out``; returns the evaluation's metrics per controller."""
    from fisher.learn.policy import load_policy
    from fisher.learn.train import TrainConfig
    from fisher.policies import make_policy
    out = Path(out)
    out.mkdir(exist_ok=True)
    stamp_folder(out, cfg.folder_settings())
    say = print if progress else (lambda *a, **k: None)
    say(f"[1/5] demonstrations: {cfg.n_demos} episodes of apf (sim2sim), randomised layouts", flush=True)
    _record(out / "demos.npz", make_policy("apf"), "apf", cfg, 0, cfg.n_demos)
    spec = RunSpec("pipeline", "madac", cfg.scenario, cfg.n_agents, cfg.seed, cfg.n_demos, cfg.quick,
                   cfg.madac_episodes, cfg.bc_steps, bc_weight=cfg.bc_weight)
    seeds = TrainConfig(scenario=cfg.scenario, n_agents=cfg.n_agents,
                        eval_episodes=1 if cfg.quick else 5).eval_seeds()
    reference = _reference(out, cfg, seeds)
    say(f"[2/5] MADAC: {cfg.madac_episodes} training episodes", flush=True)
    rows = run_one(dataclasses.asdict(spec), str(out / "madac"), str(out / "demos.npz"), reference)
    say(f"      normalised reward at episode {rows[-1]['episode']}: {rows[-1]['normalised_reward']:.2f}")
    say(f"[3/5] offline dataset: {cfg.collect_episodes} episodes of the MADAC policy", flush=True)
    _record(out / "offline.npz", load_policy(out / "madac"), f"madac:{out / 'madac'}", cfg, 300_000,
            cfg.collect_episodes)
    say(f"[4/5] MAIGDT: {cfg.maigdt_steps} gradient steps, conditioned on the first demonstration", flush=True)
    _maigdt(out, cfg, reference)
    say(f"[5/5] evaluation: APF, MPC, MADAC, MAIGDT on {cfg.eval_episodes} episode(s)", flush=True)
    return _evaluate(out, cfg)
