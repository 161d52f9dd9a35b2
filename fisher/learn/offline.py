"""The offline training loop of the stage-2 learners (``fisher train cql|dt|maigdt --dataset FILE``).

A learner trains on fixed datasets (one or more files of ``fisher collect``
or ``fisher demos``, all with the run's N and observation size; their
scenarios may differ from the evaluation scenario, e.g. scenarios 1-5 for
G1/G2): every loop step is one gradient step on a batch from the learner's
sampler.  Every ``eval_every`` gradient steps the deterministic policy is
evaluated on fixed seeds of ``scenario`` (sim2) and its normalised reward
logged, exactly as the online loop (:mod:`fisher.learn.train`) does.

Outputs in the run folder, as stage 1's: ``config.json``, ``log.csv``,
``curve.png`` (normalised reward against gradient steps),
``checkpoint.safetensors`` (weights, optimisers, the sampler's and torch's
RNG states, the log, the datasets' digests; written atomically every
``checkpoint_every`` gradient steps and at the end) and the learner's policy
file (``policy.safetensors``: what ``cql:RUN`` loads).  :func:`train_offline`
with ``resume=True`` continues from the checkpoint and reaches the same
weights and log as an uninterrupted run (up to wall-clock times): the
datasets are re-read (their content checked against the digests) and the
sampler and learner rebuilt from them, then the checkpoint's state loaded.

Offline learner interface (CQL, DT and MAIGDT: their config and learner classes are in
:data:`LEARNERS`).  The loop calls, and nothing else:

* ``Learner.from_datasets(config, datasets, n_agents, obs_dim, action_low, action_high, scenario)``
  -> a fresh learner (an ``nn.Module``; whatever it derives from the data, e.g. an
  observation scaler, MAIGDT's conditioning demonstration or DT's target return of the
  evaluation ``scenario``, must be a deterministic function of the datasets and its config);
* ``learner.summary()`` -> a JSON dict of what it derived (``config.json``'s ``"derived"``);
* ``learner.make_sampler(datasets, seed)`` -> a sampler with ``sample(batch_size)``
  -> batch and ``rng`` (the numpy Generator behind every draw: its state is checkpointed);
* ``learner.batch_size``; ``learner.update(batch) -> dict[str, float]`` (one gradient
  step; the keys it logs are ``Learner.LOG_FIELDS``); ``learner.updates`` (its step count);
* ``learner.evaluation_actor()`` -> ``act(obs (E, N, D)) -> actions (E, N, 2)``, the
  deterministic team policy of one batch of evaluation episodes (a fresh one per
  evaluation, so that a sequence model can keep its context; it may have
  ``observe(reward_terms, reward_config)`` to be told each step's rewards, as DT does:
  :func:`~fisher.learn.evaluate.batch_returns`);
* ``learner.optimizers()`` -> ``{name: torch optimiser}``;
* ``learner.save_policy(path, meta)``: the policy file;
* ``Learner.algorithm``: its name (:data:`fisher.learn.names.OFFLINE`).

The torch RNG is global (as in the online loop), checkpointed after each evaluation.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from fisher.data.dataset import Dataset, check_fits, check_held_out, load_dataset
from fisher.learn.checkpoint import (load_checkpoint, load_module, load_optimizer, module_arrays, optimizer_arrays,
                                     rng_state, save_checkpoint, set_rng_state)
from fisher.learn.cql import CQLConfig, CQLLearner
from fisher.learn.dt import DTConfig, DTLearner
from fisher.learn.evaluate import NormalisedReward, batch_returns
from fisher.learn.maigdt import MAIGDTLearner, MAIGDTOfflineConfig
from fisher.learn.names import OFFLINE
from fisher.learn.policy import POLICY_FILE
from fisher.learn.runfiles import (check_same_config, clear_unstarted_run, config_differences, dataset_entry,
                                   file_digest, from_dict, plot_curve, same_dataset, write_json, write_log)
from fisher.sim.config import config_with_overrides
from fisher.sim.scenarios import get_scenario

CHECKPOINT_FILE = "checkpoint.safetensors"
CHECKPOINT_KIND = "offline-training"
# Meta key of a kept copy of a finished run (tools/keep_runs.py): its learner and optimiser state are
# dropped, so it is read back (rows, datasets, policy file) but never resumed or extended.
KEPT_KEY = "kept"
BASE_FIELDS = ("step", "wall_s", "normalised_reward", "eval_return")

# algorithm -> (config class, learner class).
LEARNERS: dict[str, tuple[type, type]] = {"cql": (CQLConfig, CQLLearner), "dt": (DTConfig, DTLearner),
                                          "maigdt": (MAIGDTOfflineConfig, MAIGDTLearner)}


@dataclass(frozen=True)
class OfflineConfig:
    """How the offline loop runs.  ``steps``, ``eval_every``, ``checkpoint_every``: gradient steps;
    evaluation on ``scenario`` (sim2, randomised layouts unless ``randomize`` is False), seeds
    ``eval_seed .. eval_seed + eval_episodes - 1``."""

    scenario: str = "1"
    n_agents: int = 2
    steps: int = 20_000
    seed: int = 0
    eval_every: int = 1000
    eval_episodes: int = 5
    eval_seed: int = 100_000
    checkpoint_every: int = 5000
    randomize: bool = True
    torch_threads: int = 1

    def __post_init__(self):
        ints = [("n_agents", 2), ("steps", 1), ("seed", 0), ("eval_every", 1), ("eval_episodes", 1),
                ("eval_seed", 0), ("checkpoint_every", 1), ("torch_threads", 1)]
        for name, low in ints:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"OfflineConfig.{name} must be an integer >= {low}, got {v!r}")
        # Checkpoints sit on evaluation points, where the logged loss averages restart.
        if self.checkpoint_every % self.eval_every:
            raise ValueError(f"OfflineConfig.checkpoint_every ({self.checkpoint_every}) must be a multiple of "
                             f"eval_every ({self.eval_every})")
        get_scenario(self.scenario)  # a ValueError now, not at the first evaluation

    def env_config(self):
        """The sim2 configuration of the evaluation episodes."""
        return config_with_overrides("sim2", {"randomize": self.randomize})

    def eval_seeds(self) -> range:
        return range(self.eval_seed, self.eval_seed + self.eval_episodes)


def algorithm_of(learner_cfg) -> str:
    for name, (cfg_cls, _) in LEARNERS.items():
        if type(learner_cfg) is cfg_cls:
            return name
    raise TypeError(f"not an offline learner config: {type(learner_cfg).__name__} (known: {list(LEARNERS)})")


def default_offline_config(algorithm: str, **learner_kw):
    """The paper's defaults of an offline ``algorithm`` (keyword arguments go to its config class)."""
    if algorithm not in LEARNERS:
        raise ValueError(f"offline algorithm must be one of {tuple(LEARNERS)} (of {OFFLINE}), got {algorithm!r}")
    return LEARNERS[algorithm][0](**learner_kw)


def config_to_json(learner_cfg, cfg: OfflineConfig) -> dict:
    return {"algorithm": algorithm_of(learner_cfg), "learner": dataclasses.asdict(learner_cfg),
            "offline": dataclasses.asdict(cfg)}


def config_from_json(doc: dict):
    algorithm = doc.get("algorithm")
    if algorithm not in LEARNERS:
        raise ValueError(f"run config: unknown offline algorithm {algorithm!r} (known: {tuple(LEARNERS)})")
    return from_dict(LEARNERS[algorithm][0], doc["learner"]), OfflineConfig(**doc["offline"])


def file_fields(learner_cfg) -> tuple[str, ...]:
    """The fields of a learner config that locate an input file (MAIGDT's ``demo`` and ``init``): where a file
    is, not how the run learns, so a run folder moved with its files still matches its config."""
    return tuple(getattr(type(learner_cfg), "FILES", ()))


def settings_json(learner_cfg, cfg: OfflineConfig) -> dict:
    """:func:`config_to_json` with each file location replaced by whether it is given, and without
    ``checkpoint_every``: what must agree between a run folder and a wish to continue it (the files
    are checked by content; how often the state is saved does not change the run, as a resumed run
    ends where an uninterrupted one does)."""
    doc = config_to_json(learner_cfg, cfg)
    for name in file_fields(learner_cfg):
        doc["learner"][name] = None if doc["learner"][name] is None else "<a file>"
    del doc["offline"]["checkpoint_every"]
    return doc


def _without_sources(summary):
    """A learner's summary without its "source" entries (file names), for comparing what was taken."""
    if isinstance(summary, dict):
        return {k: _without_sources(v) for k, v in summary.items() if k != "source"}
    return summary


def check_datasets(datasets: list[Dataset], cfg: OfflineConfig, names=None) -> None:
    """ValueError unless every dataset fits the run: sim2, N AUVs and the observation size of the
    evaluation env (scenarios may differ: the evaluation scenario need not be in the data), and no
    episode of the evaluation scenario on an evaluation seed."""
    if not datasets:
        raise ValueError("an offline run needs at least one dataset")
    obs_dim = cfg.env_config().obs_dim(cfg.n_agents)
    for k, ds in enumerate(datasets):
        try:
            check_fits(ds, cfg.n_agents, obs_dim, "sim2")
            check_held_out(ds, cfg.scenario, cfg.eval_seeds())
        except ValueError as e:
            raise ValueError(f"{names[k] if names else f'dataset {k}'}: {e}") from None


class _OfflineRun:
    """Everything the loop changes, so that a checkpoint can hold it all."""

    def __init__(self, learner_cfg, cfg: OfflineConfig, datasets: list[Dataset], reference: NormalisedReward):
        self.cfg, self.learner_cfg, self.reference = cfg, learner_cfg, reference
        self.algorithm = algorithm_of(learner_cfg)
        check_datasets(datasets, cfg)
        self.env_cfg = cfg.env_config()
        lim = self.env_cfg.limits
        low, high = lim.box()
        self.obs_dim = self.env_cfg.obs_dim(cfg.n_agents)
        torch.manual_seed(cfg.seed)
        self.learner = LEARNERS[self.algorithm][1].from_datasets(learner_cfg, datasets, cfg.n_agents, self.obs_dim,
                                                                 low, high, cfg.scenario)
        self.sampler = self.learner.make_sampler(datasets, cfg.seed)
        self.fields = BASE_FIELDS + tuple(self.learner.LOG_FIELDS)
        self.wall_s = 0.0
        self.rows: list[dict] = []
        self.losses: dict[str, list[float]] = {}
        self.datasets: list[dict] = []  # path and digest of every file, for resume

    @property
    def steps(self) -> int:
        return self.learner.updates

    def step(self) -> None:
        out = self.learner.update(self.sampler.sample(self.learner.batch_size))
        for k, v in out.items():
            self.losses.setdefault(k, []).append(v)

    def evaluate(self) -> dict:
        cfg = self.cfg
        returns = batch_returns(self.learner.evaluation_actor(), cfg.scenario, cfg.n_agents, self.env_cfg,
                                cfg.eval_seeds())
        row = {"step": self.steps, "wall_s": round(self.wall_s, 2), "normalised_reward": self.reference(returns),
               "eval_return": float(np.mean(returns))}
        for k in self.fields[len(BASE_FIELDS):]:
            row[k] = float(np.mean(self.losses[k])) if self.losses.get(k) else float("nan")
        self.losses = {}
        self.rows.append(row)
        return row

    # --- checkpoints ---
    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        arrays, opts = module_arrays("learner", self.learner), {}
        for name, opt in self.learner.optimizers().items():
            a, doc = optimizer_arrays(name, opt)
            arrays.update(a)
            opts[name] = doc
        arrays["torch_rng"] = torch.get_rng_state().numpy()
        meta = {"kind": CHECKPOINT_KIND, "algorithm": self.algorithm, "n_agents": self.cfg.n_agents,
                "obs_dim": self.obs_dim, "config": config_to_json(self.learner_cfg, self.cfg), "optimizers": opts,
                "counters": {"steps": self.steps, "wall_s": self.wall_s},
                "rngs": {"sampler": rng_state(self.sampler.rng)}, "reference": dataclasses.asdict(self.reference),
                "rows": self.rows, "datasets": self.datasets, "derived": self.learner.summary()}
        return arrays, meta

    def restore(self, arrays: dict[str, np.ndarray], meta: dict, source: str) -> None:
        # What the learner took from its data files (MAIGDT: the conditioning demonstration) must be
        # what the run began with, wherever the files are now; the datasets are checked by digest.
        now = json.loads(json.dumps(self.learner.summary()))
        if "derived" in meta and _without_sources(now) != _without_sources(meta["derived"]):
            raise ValueError(f"{source}: the run's data changed since it began (it took {meta['derived']}, the files "
                             f"now give {self.learner.summary()})")
        for name in getattr(self.learner, "DATA_BUFFERS", ()):  # and by content (the checkpoint holds them)
            stored, given = arrays.get(f"learner/{name}"), getattr(self.learner, name).detach().cpu().numpy()
            if stored is not None and (stored.shape != given.shape or not np.array_equal(stored, given)):
                raise ValueError(f"{source}: the {name} the files now give (shape {given.shape}) is not the one the "
                                 f"run began with (shape {stored.shape})")
        load_module("learner", self.learner, arrays, source)
        for name, opt in self.learner.optimizers().items():
            load_optimizer(name, opt, arrays, meta["optimizers"][name], source)
        torch.set_rng_state(torch.from_numpy(np.array(arrays["torch_rng"])))
        set_rng_state(self.sampler.rng, meta["rngs"]["sampler"])
        self.learner.updates, self.wall_s = meta["counters"]["steps"], meta["counters"]["wall_s"]
        self.rows = list(meta["rows"])

    def write_progress(self, out: Path) -> None:
        """log.csv and curve.png of the evaluations so far (after each one: checkpoints may be far apart)."""
        write_log(self.rows, out / "log.csv", self.fields)
        plot_curve(self.rows, out / "curve.png", f"{self.algorithm.upper()} (offline), scenario "
                   f"{self.cfg.scenario}, N = {self.cfg.n_agents}, seed {self.cfg.seed}",
                   x="step", xlabel="gradient steps")

    def write_outputs(self, out: Path) -> None:
        self.write_progress(out)
        self.learner.save_policy(out / POLICY_FILE, {"scenario": self.cfg.scenario, "steps": self.steps,
                                                     "seed": self.cfg.seed, "offline": True})
        save_checkpoint(out / CHECKPOINT_FILE, *self.state())


def resume_info(out) -> dict:
    """What an offline run folder's checkpoint says about the run: config, counters, datasets."""
    _, meta = load_checkpoint(Path(out) / CHECKPOINT_FILE, CHECKPOINT_KIND)
    return meta


def _as_paths(dataset_paths) -> list[Path]:
    if dataset_paths is None:
        return []
    if isinstance(dataset_paths, (str, Path)):
        return [Path(dataset_paths)]
    return [Path(p) for p in dataset_paths]


def check_extend_to(meta: dict, extend_to) -> None:
    """ValueError unless the run of checkpoint metadata ``meta`` can go on to ``extend_to`` steps:
    at least its budget, and stopped on its evaluation grid (so the extended log is a longer run's)."""
    done, offline = int(meta["counters"]["steps"]), meta["config"]["offline"]
    total, every = int(offline["steps"]), int(offline["eval_every"])
    if isinstance(extend_to, bool) or not isinstance(extend_to, int) or not total <= extend_to < 10 ** 9:
        raise ValueError(f"extend_to must be an integer in [{total}, 1e9) (the run's budget is {total}), "
                         f"got {extend_to!r}")
    if done % every:
        raise ValueError(f"extend_to: the run stopped at step {done}, off its evaluation grid (every {every}); "
                         "only a run stopped on it extends to a longer run's log")


def resumed_learner(meta: dict, moved, out):
    """The learner config of the checkpointed run in ``out`` (``meta``: its checkpoint's), with
    the new places of its files where ``moved`` (None, or a config of the same settings) gives
    them; ValueError for another config or a file that is not where the run will read it."""
    learner_cfg, cfg = config_from_json(meta["config"])
    if moved is not None:
        if type(moved) is not type(learner_cfg):
            raise ValueError(f"{out}: a {meta['algorithm']} run; resume it with its own config, not a "
                             f"{type(moved).__name__}")
        check_same_config(settings_json(learner_cfg, cfg), settings_json(moved, cfg), out)
        learner_cfg = dataclasses.replace(learner_cfg, **{f: getattr(moved, f) for f in file_fields(moved)})
    for name in file_fields(learner_cfg):
        where = getattr(learner_cfg, name)
        if where is not None and not Path(where).is_file():
            raise ValueError(f"{name} file {where!r} of the run in {str(out)!r} is not there; if it moved, give "
                             f"its new place (fisher train --resume RUN --{name} FILE)")
    return learner_cfg


def train_offline(learner_cfg, cfg: OfflineConfig | None, dataset_paths, out,
                  reference: NormalisedReward | None = None, resume: bool = False,
                  progress: bool = True, extend_to: int | None = None,
                  checkpoint_every: int | None = None) -> list[dict]:
    """Train (or, with ``resume``, continue) an offline run in folder ``out``; returns the log rows.

    ``learner_cfg`` picks the algorithm (:func:`algorithm_of`, e.g. a :class:`CQLConfig`);
    ``dataset_paths``: one dataset file or a list of them; ``reference`` (needed for a new
    run): the random and expert returns of the normalised reward.  An existing, non-empty
    ``out`` is refused.  A resumed run reads its configuration, reference and dataset paths
    from the checkpoint; ``dataset_paths`` None, or the same files moved, in the same order
    (their content is checked against the checkpoint's digests), and ``learner_cfg`` None, or
    a config whose :func:`file_fields` give the new places of the learner's files (MAIGDT's
    demonstration and initial model, checked by what the learner takes from them).  ``extend_to`` (resume only): a
    new total of gradient steps, at least the run's, for a run that should go on for longer; its
    steps done must be on the evaluation grid (so the extended log is a longer run's), and the
    checkpoint and config.json say the new budget at once.  ``checkpoint_every`` (resume only): a
    new checkpoint interval in gradient steps, a multiple of the run's ``eval_every``.
    """
    out = Path(out)
    for name, value in (("extend_to", extend_to), ("checkpoint_every", checkpoint_every)):
        if value is not None and not resume:
            raise ValueError(f"{name} continues a run: give it with resume=True")
    paths, new_interval = _as_paths(dataset_paths), False
    if resume:
        arrays, meta = load_checkpoint(out / CHECKPOINT_FILE, CHECKPOINT_KIND)
        if KEPT_KEY in meta:
            raise ValueError(f"{out}: a kept copy of a finished run, without its training state ({meta[KEPT_KEY]}): "
                             "its rows and policy file are read back, but it cannot be resumed or extended; "
                             "start a new run from its policy file instead (--init)")
        learner_cfg, cfg = resumed_learner(meta, learner_cfg, out), config_from_json(meta["config"])[1]
        if extend_to is not None:
            check_extend_to(meta, extend_to)
            cfg = dataclasses.replace(cfg, steps=extend_to)
        new_interval = checkpoint_every is not None and checkpoint_every != cfg.checkpoint_every
        if new_interval:
            cfg = dataclasses.replace(cfg, checkpoint_every=checkpoint_every)  # __post_init__ checks the value
        stored = meta["datasets"]
        paths = paths or [Path(d["path"]) for d in stored]
        if len(paths) != len(stored):
            raise ValueError(f"{out}: the run was trained on {len(stored)} dataset(s), {len(paths)} given")
        for p, d in zip(paths, stored):
            if not p.is_file():
                raise ValueError(f"dataset {str(p)!r} of the run in {str(out)!r} is not there; if it moved, give its "
                                 "new place (fisher train --resume RUN --dataset FILE ...)")
            if not same_dataset(p, d):
                raise ValueError(f"{p}: not the dataset this run was trained on (content differs)")
        datasets = [load_dataset(p) for p in paths]
        torch.set_num_threads(cfg.torch_threads)
        run = _OfflineRun(learner_cfg, cfg, datasets, NormalisedReward(**meta["reference"]))
        run.restore(arrays, meta, str(out / CHECKPOINT_FILE))
    else:
        if reference is None:
            raise ValueError("a new run needs the reference returns (random, expert) of its normalised reward")
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise ValueError(f"run folder {str(out)!r} exists and is not empty; resume it or choose another")
        reference.check_seeds(cfg.eval_seeds())
        algorithm_of(learner_cfg)
        if not paths:
            raise ValueError("an offline run needs at least one dataset file")
        datasets = [load_dataset(p) for p in paths]
        check_datasets(datasets, cfg, [str(p) for p in paths])
        torch.set_num_threads(cfg.torch_threads)
        run = _OfflineRun(learner_cfg, cfg, datasets, reference)
        out.mkdir(exist_ok=True)
        doc = dict(config_to_json(learner_cfg, cfg), derived=run.learner.summary())
        write_json(doc, out / "config.json")
    run.datasets = [dataset_entry(p) for p in paths]
    if extend_to is not None or new_interval:
        # The new budget or interval, in the checkpoint first (what resume reads), then config.json.
        save_checkpoint(out / CHECKPOINT_FILE, *run.state())
        write_json(dict(config_to_json(learner_cfg, cfg), derived=run.learner.summary()), out / "config.json")
    bar = tqdm(total=cfg.steps, initial=min(run.steps, cfg.steps), disable=not progress,
               desc=f"{run.algorithm} N={cfg.n_agents} seed {cfg.seed}", unit="step")
    t0 = time.perf_counter()
    while run.steps < cfg.steps:
        run.step()
        bar.update(1)
        finished = run.steps >= cfg.steps
        run.wall_s += time.perf_counter() - t0
        if run.steps % cfg.eval_every == 0 or finished:
            row = run.evaluate()
            bar.set_postfix(norm_reward=f"{row['normalised_reward']:.2f}")
            if not (run.steps % cfg.checkpoint_every == 0 or finished):
                run.write_progress(out)
        if run.steps % cfg.checkpoint_every == 0 or finished:
            run.write_outputs(out)
        t0 = time.perf_counter()  # evaluation and checkpoints are not training time
    bar.close()
    return run.rows


def train_offline_to_end(learner_cfg, cfg: OfflineConfig, dataset_paths, out, reference: NormalisedReward,
                         progress: bool = False) -> list[dict]:
    """What an experiment's task wants of an offline run folder: read back a finished run's
    rows, resume an unfinished one from its checkpoint, or train a new one (a folder stopped
    before its first checkpoint holds nothing to keep and is cleared first).  ValueError if the
    folder holds a run of another config than ``learner_cfg`` and ``cfg``."""
    out = Path(out)
    if (out / CHECKPOINT_FILE).is_file():
        _, meta = load_checkpoint(out / CHECKPOINT_FILE, CHECKPOINT_KIND)
        # Through the config classes, so fields added since the run was made read as their defaults;
        # file locations aside, so that an experiment folder moved with its files goes on.
        check_same_config(settings_json(*config_from_json(meta["config"])), settings_json(learner_cfg, cfg), out)
        if _finished(meta):
            check_trained_on(meta, dataset_paths, out, getattr(learner_cfg, "init", None))
            return meta["rows"]
        return train_offline(learner_cfg, None, dataset_paths, out, resume=True, progress=progress,
                             checkpoint_every=cfg.checkpoint_every)
    clear_unstarted_run(out)
    return train_offline(learner_cfg, cfg, dataset_paths, out, reference=reference, progress=progress)


def _finished(meta: dict) -> bool:
    return meta["counters"]["steps"] >= meta["config"]["offline"]["steps"]


def run_finished(out) -> bool:
    """True if folder ``out`` holds an offline run that has reached its step budget."""
    path = Path(out) / CHECKPOINT_FILE
    return path.is_file() and _finished(load_checkpoint(path, CHECKPOINT_KIND)[1])


def check_trained_on(meta: dict, dataset_paths, out, init=None) -> None:
    """ValueError unless ``dataset_paths`` are, file for file, the datasets the run in ``out``
    was trained on (their digests in the checkpoint's ``meta``), and ``init`` (a MAIGDT run's
    initial model file, or None) the file it started from: a finished run is only read back as
    the result of the inputs it is asked about."""
    stored, paths = meta["datasets"], [Path(p) for p in dataset_paths]
    if len(paths) != len(stored) or not all(same_dataset(p, d) for p, d in zip(paths, stored)):
        raise ValueError(f"{out}: the finished run was trained on other data than {[str(p) for p in paths]} "
                         "hold now; move the run folder away to train it again on them")
    began = meta.get("derived", {}).get("init")
    if init is not None and (began is None or not Path(init).is_file() or file_digest(init) != began["sha256"]):
        raise ValueError(f"{out}: the finished run did not start from the model {str(init)!r} holds now; move the "
                         "run folder away to train it again from it")


def finished_rows(out, learner_cfg, cfg: OfflineConfig) -> list[dict] | None:
    """The log rows of the finished offline run of these settings in folder ``out``, or None (no
    run, unfinished, or a run of other settings, e.g. one extended by hand past the budget ``cfg``
    gives).  Settings compare as :func:`train_offline_to_end` compares them (file locations aside)."""
    path = Path(out) / CHECKPOINT_FILE
    if not path.is_file():
        return None
    _, meta = load_checkpoint(path, CHECKPOINT_KIND)
    if config_differences(settings_json(*config_from_json(meta["config"])), settings_json(learner_cfg, cfg)):
        return None
    return meta["rows"] if _finished(meta) else None
