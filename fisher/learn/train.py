"""The online training loop of the stage-1 learners.

Off-policy learners (MADAC, MAIDAC: Algorithm 1; SAC+CTDE on the env's
reward) on a :class:`~fisher.sim.batch.BatchEnv` of ``n_envs`` sim2 episodes
with same-step autoreset: every batch step, each AUV acts on its own
observation (uniformly random actions for the first ``warmup_steps``
transitions), the joint transitions go into the replay buffer (absorbing
states at terminations), and the learner takes ``updates_per_step`` steps
(MADAC: a discriminator step and a SAC step of every agent).  The learner is
chosen by the type of its config: :class:`MADACConfig` (``disc.centralised``
False: MAIDAC), :class:`SACCTDEConfig` or :class:`GAILPPOConfig`.  GAIL+PPO
is on-policy: one loop step is a whole PPO iteration (``ppo.rollout_steps``
batch steps of the current policy, then discriminator and PPO updates;
``warmup_steps`` and ``updates_per_step`` do not apply), and evaluations and
checkpoints fall on iteration boundaries, where the rollout is empty.  A "training episode" is one
finished env episode; every ``eval_every`` of them the deterministic policy
is evaluated on fixed seeds and its normalised reward logged.

Outputs in the run folder: ``log.csv``, ``curve.png``, ``checkpoint.safetensors``
(everything the next steps depend on: weights, optimisers, both buffers, the
environment's state, the RNG states, the log; written atomically every
``checkpoint_every`` episodes and at the end) and ``policy.safetensors``
(the actors and scaler, what ``madac:RUN`` loads) and ``policy_best.safetensors`` (the actors
at the best evaluation so far, ``madac:RUN/policy_best.safetensors``; chosen on the
evaluation seeds, so judge it on others: ``fisher evaluate``).  :func:`train` with
``resume=True`` continues from the checkpoint and reaches the same weights and
log as an uninterrupted run (up to wall-clock times).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from fisher.data.dataset import Dataset, check_fits, check_held_out, load_dataset
from fisher.learn.buffers import ObservationScaler, ReplayBuffer, RolloutBuffer
from fisher.learn.checkpoint import (load_checkpoint, load_module, load_optimizer, module_arrays, optimizer_arrays,
                                     rng_state, save_checkpoint, set_rng_state)
from fisher.learn.discriminator import DiscriminatorConfig
from fisher.learn.evaluate import NormalisedReward, batch_returns
from fisher.learn.gail_ppo import GAILPPO, GAILPPOConfig
from fisher.learn.madac import MADAC, MADACConfig
from fisher.learn.names import ALGORITHMS
from fisher.learn.ppo import PPOConfig
from fisher.learn.policy import POLICY_FILE, save_policy
from fisher.learn.runfiles import (check_run_seed, check_same_config, clear_unstarted_run, config_differences,
                                   dataset_entry, from_dict, plot_curve, same_dataset, training_env_seed, write_json,
                                   write_log)
from fisher.learn.sac import SACConfig
from fisher.learn.sac_ctde import SACCTDE, SACCTDEConfig
from fisher.sim.batch import BatchEnv
from fisher.sim.config import config_with_overrides
from fisher.sim.names import REWARD_SETTINGS
from fisher.sim.scenarios import get_scenario

CHECKPOINT_FILE = "checkpoint.safetensors"
BEST_POLICY_FILE = "policy_best.safetensors"  # the actors at the run's best evaluation so far
CHECKPOINT_KIND = "training"
LOG_FIELDS = ("episode", "env_steps", "updates", "wall_s", "normalised_reward", "eval_return", "disc_loss",
              "grad_penalty", "disc_accuracy", "disc_reward", "critic_loss", "actor_loss", "alpha", "env_reward")


@dataclass(frozen=True)
class TrainConfig:
    """What to train on and how the loop runs.  ``episodes``: finished env episodes to train for."""

    scenario: str = "1"
    n_agents: int = 2
    episodes: int = 120
    seed: int = 0
    n_envs: int = 4
    warmup_steps: int = 2000
    updates_per_step: int = 2  # learner steps per batch step: update-to-data ratio updates_per_step / n_envs
    buffer_capacity: int = 300_000
    eval_every: int = 10
    eval_episodes: int = 5
    eval_seed: int = 100_000  # evaluation layouts: seeds eval_seed .. eval_seed + eval_episodes - 1
    checkpoint_every: int = 10
    randomize: bool = True
    torch_threads: int = 1
    bc_steps: int = 0  # behaviour-cloning warm start of the actors (not in the paper; reported when used)
    reward_setting: str = "cooperative"  # the env's reward (what SAC+CTDE learns from; evaluation is cooperative)

    def __post_init__(self):
        ints = [("n_agents", 2), ("episodes", 1), ("n_envs", 1), ("warmup_steps", 0), ("updates_per_step", 0),
                ("buffer_capacity", 1000), ("eval_every", 1), ("eval_episodes", 1), ("eval_seed", 0),
                ("checkpoint_every", 1), ("torch_threads", 1), ("bc_steps", 0)]
        check_run_seed(self.seed, "TrainConfig")
        for name, low in ints:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"TrainConfig.{name} must be an integer >= {low}, got {v!r}")
        if self.reward_setting not in REWARD_SETTINGS:
            raise ValueError(f"TrainConfig.reward_setting must be one of {REWARD_SETTINGS}, got "
                             f"{self.reward_setting!r}")
        # Checkpoints sit on evaluation points, where the logged loss averages restart.
        if self.checkpoint_every % self.eval_every:
            raise ValueError(f"TrainConfig.checkpoint_every ({self.checkpoint_every}) must be a multiple of "
                             f"eval_every ({self.eval_every})")

    def env_config(self):
        """The sim2 configuration of training and evaluation episodes."""
        return config_with_overrides("sim2", {"randomize": self.randomize, "reward_setting": self.reward_setting})

    def eval_seeds(self) -> range:
        return range(self.eval_seed, self.eval_seed + self.eval_episodes)

    def train_seed(self, row: int) -> int:
        """First env seed of batch row ``row``: far from the evaluation seeds."""
        return training_env_seed(self.seed, row)


LearnerConfig = MADACConfig | SACCTDEConfig | GAILPPOConfig


def algorithm_of(learner: LearnerConfig) -> str:
    """The algorithm a learner config trains: "madac", "maidac", "sac-ctde" or "gail-ppo"."""
    if isinstance(learner, MADACConfig):
        return "madac" if learner.disc.centralised else "maidac"
    if isinstance(learner, SACCTDEConfig):
        return "sac-ctde"
    if isinstance(learner, GAILPPOConfig):
        return "gail-ppo"
    raise TypeError(f"not a learner config: {type(learner).__name__}")


def needs_demos(algorithm: str) -> bool:
    """Imitation learners need demonstrations; SAC+CTDE learns from the env's reward."""
    return algorithm in ("madac", "maidac", "gail-ppo")


def default_learner_config(algorithm: str, hidden: int = 128) -> LearnerConfig:
    """The paper's defaults of ``algorithm`` with MLPs of ``hidden`` units."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    if algorithm == "gail-ppo":
        return GAILPPOConfig(ppo=PPOConfig(hidden=hidden), disc=DiscriminatorConfig(hidden=hidden))
    sac = SACConfig(hidden=hidden)
    if algorithm == "sac-ctde":
        return SACCTDEConfig(sac=sac)
    return MADACConfig(sac=sac, disc=DiscriminatorConfig(hidden=hidden, centralised=algorithm == "madac"))


_CONFIG_TYPES = {"madac": MADACConfig, "maidac": MADACConfig, "sac-ctde": SACCTDEConfig,
                 "gail-ppo": GAILPPOConfig}


def config_to_json(learner: LearnerConfig, train_cfg: TrainConfig) -> dict:
    return {"algorithm": algorithm_of(learner), "learner": dataclasses.asdict(learner),
            "train": dataclasses.asdict(train_cfg)}


def config_from_json(doc: dict) -> tuple[LearnerConfig, TrainConfig]:
    algorithm = doc.get("algorithm")
    if algorithm not in _CONFIG_TYPES:
        raise ValueError(f"run config: unknown algorithm {algorithm!r} (known: {ALGORITHMS})")
    return from_dict(_CONFIG_TYPES[algorithm], doc["learner"]), TrainConfig(**doc["train"])


def check_demos(demos: Dataset, cfg: TrainConfig) -> None:
    """ValueError unless the demonstrations fit the run: sim2, the same scenario, N and observation size,
    none recorded on the evaluation seeds."""
    check_fits(demos, cfg.n_agents, cfg.env_config().obs_dim(cfg.n_agents), "sim2", what="demonstrations")
    m = demos.metadata
    if get_scenario(m["scenario"]).name != get_scenario(cfg.scenario).name:
        raise ValueError(f"demonstrations are of scenario {m['scenario']!r}, training is on scenario "
                         f"{cfg.scenario!r}")
    check_held_out(demos, cfg.scenario, cfg.eval_seeds(), "demonstrations")


def make_learner(learner_cfg: LearnerConfig, n_agents: int, obs_dim: int, low, high,
                 scaler: ObservationScaler | None):
    """The learner a config describes (``scaler`` may be None for SAC+CTDE: fitted on its first data)."""
    if isinstance(learner_cfg, MADACConfig):
        return MADAC(n_agents, obs_dim, low, high, scaler, learner_cfg)
    if isinstance(learner_cfg, GAILPPOConfig):
        return GAILPPO(n_agents, obs_dim, low, high, scaler, learner_cfg)
    return SACCTDE(n_agents, obs_dim, low, high, scaler, learner_cfg)


class _Run:
    """Everything the loop changes, so that a checkpoint can hold it all."""

    def __init__(self, learner_cfg: LearnerConfig, cfg: TrainConfig, demos: Dataset | None,
                 reference: NormalisedReward):
        self.cfg, self.learner_cfg, self.reference = cfg, learner_cfg, reference
        self.algorithm = algorithm_of(learner_cfg)
        self.env_cfg = cfg.env_config()
        lim = self.env_cfg.limits
        self.low, self.high = lim.box()
        self.env = BatchEnv(cfg.scenario, cfg.n_agents, cfg.n_envs, self.env_cfg, autoreset=True)
        obs_dim = self.env.obs_dim
        torch.manual_seed(cfg.seed)
        scaler = None
        self.expert = None
        if demos is not None:
            check_demos(demos, cfg)
            # The scaler is fitted on the expert's states (what the policy should visit).
            scaler = ObservationScaler.fit(np.concatenate([r.extras["observations"] for r in demos.episodes]))
            n_expert = sum(r.n_steps + 1 for r in demos.episodes)
            self.expert = ReplayBuffer(n_expert, cfg.n_agents, obs_dim, self.low, self.high, seed=cfg.seed + 1)
            self.expert.add_dataset(demos)
        elif needs_demos(self.algorithm):
            raise ValueError(f"{self.algorithm} learns from demonstrations: give a dataset")
        self.learner = make_learner(learner_cfg, cfg.n_agents, obs_dim, self.low, self.high, scaler)
        self.replay = self._make_experience_buffer(obs_dim)
        self.warmup_rng = np.random.default_rng(cfg.seed + 2)
        self.obs, _ = self.env.reset(seed=[cfg.train_seed(b) for b in range(cfg.n_envs)])
        self.env_steps = self.episodes = 0
        self.wall_s = 0.0
        self.rows: list[dict] = []
        self.losses: dict[str, list[float]] = {}
        self.demos: dict | None = None

    def _make_experience_buffer(self, obs_dim: int):
        return ReplayBuffer(self.cfg.buffer_capacity, self.cfg.n_agents, obs_dim, self.low, self.high,
                            seed=self.cfg.seed)

    def _ensure_scaler(self) -> None:
        """Without demonstrations, the scaler is fitted on the real states of the first data."""
        if self.learner.scaler is None:
            real = self.replay.obs[:self.replay.size][..., -1] < 0.5
            self.learner.scaler = ObservationScaler.fit(self.replay.obs[:self.replay.size][real][:, :-1])

    # --- one batch step: act, store, learn ---
    def step(self) -> int:
        cfg = self.cfg
        if self.env_steps < cfg.warmup_steps:
            shape = (cfg.n_envs, cfg.n_agents)
            actions = np.stack([self.warmup_rng.uniform(self.low[k], self.high[k], shape) for k in range(2)], -1)
        else:
            actions = self.learner.act(self.obs)
        next_obs, rew, term, trunc, info = self.env.step(actions)
        self.replay.add(self.obs, info["applied_action"], info["final_obs"], rew, term)
        self.obs = next_obs
        self.env_steps += cfg.n_envs
        if self.env_steps >= cfg.warmup_steps:
            self._ensure_scaler()
            bs = self.learner_cfg.sac.batch_size
            for _ in range(cfg.updates_per_step):
                expert = self.expert.sample(bs) if self.expert is not None else None
                out = self.learner.update(self.replay.sample(bs), expert)
                for k, v in out.items():
                    self.losses.setdefault(k, []).append(v)
        ended = int((term | trunc).sum())
        self.episodes += ended
        return ended

    def evaluate(self) -> dict:
        cfg = self.cfg
        self._ensure_scaler()
        returns = batch_returns(lambda o: self.learner.act(o, deterministic=True), cfg.scenario, cfg.n_agents,
                                self.env_cfg, cfg.eval_seeds())
        row = {"episode": self.episodes, "env_steps": self.env_steps, "updates": self.learner.updates,
               "wall_s": round(self.wall_s, 2), "normalised_reward": self.reference(returns),
               "eval_return": float(np.mean(returns))}
        for k in LOG_FIELDS[6:]:
            row[k] = float(np.mean(self.losses[k])) if self.losses.get(k) else float("nan")
        self.losses = {}
        self.rows.append(row)
        return row

    # --- checkpoints ---
    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        arrays, opts = {}, {}
        arrays.update(module_arrays("learner", self.learner))
        for name, opt in self.learner.optimizers().items():
            a, doc = optimizer_arrays(name, opt)
            arrays.update(a)
            opts[name] = doc
        if isinstance(self.replay, ReplayBuffer):  # an on-policy rollout is empty at checkpoints
            arrays.update({f"replay/{k}": v for k, v in self.replay.state_arrays().items()})
        arrays.update({f"env/{k}": v for k, v in self.env.state_arrays().items()})
        arrays["obs"] = self.obs
        arrays["torch_rng"] = torch.get_rng_state().numpy()
        if self.learner.scaler is not None:
            arrays["scaler/mean"] = self.learner.scaler.mean.numpy()
            arrays["scaler/std"] = self.learner.scaler.std.numpy()
        meta = {"kind": CHECKPOINT_KIND, "algorithm": self.algorithm, "n_agents": self.cfg.n_agents,
                "obs_dim": self.env.obs_dim, "config": config_to_json(self.learner_cfg, self.cfg),
                "optimizers": opts, "counters": {"env_steps": self.env_steps, "episodes": self.episodes,
                                                 "updates": self.learner.updates, "wall_s": self.wall_s},
                "rngs": {"replay": rng_state(self.replay.rng) if isinstance(self.replay, ReplayBuffer) else None,
                         "warmup": rng_state(self.warmup_rng),
                         "expert": rng_state(self.expert.rng) if self.expert is not None else None},
                "reference": dataclasses.asdict(self.reference), "rows": self.rows, "demos": self.demos}
        return arrays, meta

    def restore(self, arrays: dict[str, np.ndarray], meta: dict, source: str) -> None:
        if "scaler/mean" in arrays:
            self.learner.scaler = ObservationScaler(arrays["scaler/mean"], arrays["scaler/std"])
        load_module("learner", self.learner, arrays, source)
        for name, opt in self.learner.optimizers().items():
            load_optimizer(name, opt, arrays, meta["optimizers"][name], source)
        if isinstance(self.replay, ReplayBuffer):
            self.replay.load_state_arrays({k[7:]: v for k, v in arrays.items() if k.startswith("replay/")})
            set_rng_state(self.replay.rng, meta["rngs"]["replay"])
        self.env.load_state_arrays({k[4:]: v for k, v in arrays.items() if k.startswith("env/")})
        self.obs = np.array(arrays["obs"])
        torch.set_rng_state(torch.from_numpy(np.array(arrays["torch_rng"])))
        c = meta["counters"]
        self.env_steps, self.episodes, self.learner.updates, self.wall_s = (
            c["env_steps"], c["episodes"], c["updates"], c["wall_s"])
        if self.expert is not None:
            set_rng_state(self.expert.rng, meta["rngs"]["expert"])
        set_rng_state(self.warmup_rng, meta["rngs"]["warmup"])
        self.rows = list(meta["rows"])

    def save_policy(self, path: Path) -> None:
        nets = self.learner_cfg.ppo if isinstance(self.learner_cfg, GAILPPOConfig) else self.learner_cfg.sac
        meta = {"algorithm": self.algorithm, "n_agents": self.cfg.n_agents, "obs_dim": self.env.obs_dim,
                "hidden": nets.hidden, "layers": nets.layers, "scenario": self.cfg.scenario,
                "reward_setting": self.cfg.reward_setting, "episodes": self.episodes, "seed": self.cfg.seed}
        if self.rows:
            meta["normalised_reward"] = self.rows[-1]["normalised_reward"]
        save_policy(path, self.learner.actor, self.learner.scaler, meta)

    def save_if_best(self, out: Path) -> None:
        """After an evaluation: the actors become ``policy_best.safetensors`` if their normalised
        reward is the highest of the run so far (the earliest of equals is kept)."""
        scores = [r["normalised_reward"] for r in self.rows]
        if scores and scores[-1] > max(scores[:-1], default=-np.inf):
            self.save_policy(out / BEST_POLICY_FILE)

    def write_outputs(self, out: Path, checkpoint: bool) -> None:
        write_log(self.rows, out / "log.csv", LOG_FIELDS)
        setting = "" if self.algorithm != "sac-ctde" else f" ({self.cfg.reward_setting})"
        plot_curve(self.rows, out / "curve.png", f"{self.algorithm.upper()}{setting}, scenario {self.cfg.scenario}, "
                   f"N = {self.cfg.n_agents}, seed {self.cfg.seed}")
        self.save_policy(out / POLICY_FILE)
        if checkpoint:
            save_checkpoint(out / CHECKPOINT_FILE, *self.state())


class _OnPolicyRun(_Run):
    """GAIL+PPO: one :meth:`step` is one PPO iteration (a full rollout of the current policy, then the update)."""

    def _make_experience_buffer(self, obs_dim: int):
        return RolloutBuffer(self.learner_cfg.ppo.rollout_steps, self.cfg.n_envs, self.cfg.n_agents, obs_dim)

    def step(self) -> int:
        cfg, roll = self.cfg, self.replay
        ended = 0
        while not roll.full:
            actions, extras = self.learner.explore(self.obs)
            next_obs, rew, term, trunc, info = self.env.step(actions)
            roll.add(obs=self.obs, actions=info["applied_action"], reward=rew, terminated=term, truncated=trunc,
                     next_obs=info["final_obs"], **extras)
            self.obs = next_obs
            self.env_steps += cfg.n_envs
            ended += int((term | trunc).sum())
        out = self.learner.update(roll, self.expert)
        roll.reset()
        for k, v in out.items():
            self.losses.setdefault(k, []).append(v)
        self.episodes += ended
        return ended


def _run_class(learner_cfg: LearnerConfig):
    return _OnPolicyRun if isinstance(learner_cfg, GAILPPOConfig) else _Run


def resume_info(out) -> dict:
    """What a run folder's checkpoint says about the run: config, counters, demonstrations."""
    _, meta = load_checkpoint(Path(out) / CHECKPOINT_FILE, CHECKPOINT_KIND)
    return meta


def train(learner_cfg: LearnerConfig | None, cfg: TrainConfig | None, demos_path, out,
          reference: NormalisedReward | None = None, resume: bool = False, progress: bool = True) -> list[dict]:
    """Train (or, with ``resume``, continue) a run in folder ``out``; returns the log rows.

    ``learner_cfg`` picks the algorithm (:func:`algorithm_of`); ``demos_path``:
    a dataset written by ``fisher demos`` (MADAC and MAIDAC; None for
    SAC+CTDE); ``reference`` (needed for a new run) the random and expert
    returns of the normalised reward.  A resumed run reads its configuration,
    reference and the path of its demonstrations from the checkpoint
    (``demos_path`` None, or the same file moved or the same episodes recorded
    again: its content is checked against the checkpoint's digests).
    """
    out = Path(out)
    if resume:
        arrays, meta = load_checkpoint(out / CHECKPOINT_FILE, CHECKPOINT_KIND)
        learner_cfg, cfg = config_from_json(meta["config"])
        demos = None
        if meta["demos"] is not None:
            demos_path = Path(demos_path if demos_path is not None else meta["demos"]["path"])
            if not demos_path.is_file():
                raise ValueError(f"demonstrations {str(demos_path)!r} of the run in {str(out)!r} are not there; if "
                                 "they moved, give their new place (fisher train ALGO --resume RUN --demos FILE)")
            if not same_dataset(demos_path, meta["demos"]):
                raise ValueError(f"{demos_path}: not the demonstrations this run was trained on (content differs)")
            demos = load_dataset(demos_path)
        torch.set_num_threads(cfg.torch_threads)
        run = _run_class(learner_cfg)(learner_cfg, cfg, demos, NormalisedReward(**meta["reference"]))
        run.restore(arrays, meta, str(out / CHECKPOINT_FILE))
    else:
        if reference is None:
            raise ValueError("a new run needs the reference returns (random, expert) of its normalised reward")
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise ValueError(f"run folder {str(out)!r} exists and is not empty; resume it or choose another")
        reference.check_seeds(cfg.eval_seeds())
        algorithm = algorithm_of(learner_cfg)
        if needs_demos(algorithm) != (demos_path is not None):
            raise ValueError(f"{algorithm} learns from demonstrations: give demos_path" if needs_demos(algorithm)
                             else f"{algorithm} learns from the environment's reward: it takes no demonstrations")
        if cfg.bc_steps and algorithm not in ("madac", "maidac"):
            raise ValueError(f"a behaviour-cloning warm start (bc_steps > 0) is for madac and maidac, "
                             f"not {algorithm}")
        demos = load_dataset(demos_path) if demos_path is not None else None
        torch.set_num_threads(cfg.torch_threads)
        run = _run_class(learner_cfg)(learner_cfg, cfg, demos, reference)
        if cfg.bc_steps:
            loss = run.learner.behaviour_cloning(run.expert, cfg.bc_steps)
            if progress:
                print(f"behaviour-cloning warm start: {cfg.bc_steps} steps, final loss {loss:.4f}")
        out.mkdir(exist_ok=True)
        write_json(config_to_json(learner_cfg, cfg), out / "config.json")
    if demos is not None:
        demos_path = Path(demos_path)
        run.demos = dataset_entry(demos_path)
    bar = tqdm(total=cfg.episodes, initial=min(run.episodes, cfg.episodes), disable=not progress,
               desc=f"{run.algorithm} N={cfg.n_agents} seed {cfg.seed}", unit="episode")
    next_eval = (run.episodes // cfg.eval_every + 1) * cfg.eval_every
    next_ckpt = (run.episodes // cfg.checkpoint_every + 1) * cfg.checkpoint_every
    t0 = time.perf_counter()
    while run.episodes < cfg.episodes:
        ended = run.step()
        if ended:
            bar.update(min(run.episodes, cfg.episodes) - bar.n)
        finished = run.episodes >= cfg.episodes
        run.wall_s += time.perf_counter() - t0
        t0 = time.perf_counter()
        if run.episodes >= next_eval or finished:
            row = run.evaluate()
            run.save_if_best(out)
            bar.set_postfix(norm_reward=f"{row['normalised_reward']:.2f}")
            next_eval = (run.episodes // cfg.eval_every + 1) * cfg.eval_every
        if run.episodes >= next_ckpt or finished:
            run.write_outputs(out, checkpoint=True)
            next_ckpt = (run.episodes // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        t0 = time.perf_counter()  # evaluation and checkpoints are not training time
    bar.close()
    return run.rows


def finished_rows(out, learner_cfg: LearnerConfig, cfg: TrainConfig) -> list[dict] | None:
    """The log rows of the finished run of these configs in folder ``out``, or None (no run,
    unfinished, or a run of other configs)."""
    path = Path(out) / CHECKPOINT_FILE
    if not path.is_file():
        return None
    _, meta = load_checkpoint(path, CHECKPOINT_KIND)
    # Through the config classes, as train_to_end compares them.
    if config_differences(config_to_json(*config_from_json(meta["config"])), config_to_json(learner_cfg, cfg)):
        return None
    return meta["rows"] if _finished(meta) else None


def _finished(meta: dict) -> bool:
    return meta["counters"]["episodes"] >= meta["config"]["train"]["episodes"]


def train_to_end(learner_cfg: LearnerConfig, cfg: TrainConfig, demos_path, out, reference: NormalisedReward,
                 progress: bool = False) -> list[dict]:
    """What an experiment's task wants of a run folder: read back a finished run's rows,
    resume an unfinished one from its checkpoint, or train a new one (a folder stopped before
    its first checkpoint holds nothing to keep and is cleared first).  ValueError if the folder
    holds a run of another config than ``learner_cfg`` and ``cfg``."""
    out = Path(out)
    if (out / CHECKPOINT_FILE).is_file():
        _, meta = load_checkpoint(out / CHECKPOINT_FILE, CHECKPOINT_KIND)
        # Through the config classes, so fields added since the run was made read as their defaults.
        check_same_config(config_to_json(*config_from_json(meta["config"])), config_to_json(learner_cfg, cfg), out)
        if _finished(meta):
            return meta["rows"]
        return train(None, None, demos_path, out, resume=True, progress=progress)
    clear_unstarted_run(out)
    return train(learner_cfg, cfg, demos_path, out, reference=reference, progress=progress)
