"""The paper's RL sim2sim tracker (Section IV-A): SAC trained on the waypoint task, used as a tracker.

:func:`train_rl_tracker` trains the agent-batched :class:`~fisher.learn.sac.SAC`
(one agent) on ``n_envs`` episodes of :class:`~fisher.sim.waypoint_env.WaypointBatch`
stepped together: uniformly random actions for the first ``warmup_steps``
transitions, then actions sampled from the policy; every batch step adds E
transitions to a :class:`~fisher.learn.buffers.ReplayBuffer` (nothing
terminates in this task, so no absorbing states: every transition
bootstraps) and takes ``updates_per_step`` SAC steps on the env's reward
-(distance + velocity MSE).  Observations are standardised by an
:class:`~fisher.learn.buffers.ObservationScaler` fitted on the warm-up data.
Every ``eval_every`` transitions the deterministic policy flies
``eval_episodes`` fixed episodes that start as sim2sim does, on the waypoint
at rest (:func:`evaluate_tracking`); the policy with the lowest RMS distance
after the first 5 s of those episodes is kept.

Run folder: ``log.csv`` (one row per evaluation), ``rl_tracker.safetensors``
(the best policy: a policy file of :mod:`fisher.learn.policy` with algorithm
"rl-tracker", N = 1 and the task's dt, action box, preview, vehicle and
low-level parameters in its header) and ``checkpoint.safetensors`` (SAC's
weights and optimisers, the replay buffer, the running episodes, the RNG
states and the log, written atomically every ``checkpoint_every``
transitions and at the end; ``resume=True`` continues from it).

:class:`RLTracker` has the interface of the LQR
:class:`~fisher.experts.tracker.WaypointTracker` (``reset(n_agents,
heading_rad=None)``, ``act(auv_state, auv_vel_xy, p_ref, v_ref, a_ref=None,
lead_vel=None, lead_acc=None) -> (N, 2)``), so
``Sim2SimPolicy(APFPolicy(), tracker=RLTracker.for_env(env))`` flies the APF
plan with it; every AUV runs the same actor on its own observation.

Command line (the shipped tracker):
``python -m fisher.learn.rl_tracker --out runs/rl_tracker_s0 --steps 640000 --seed 0``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from fisher.learn.buffers import ObservationScaler, ReplayBuffer, with_indicator
from fisher.learn.checkpoint import (load_checkpoint, load_module, load_optimizer, module_arrays, optimizer_arrays,
                                     rng_state, save_checkpoint, set_rng_state)
from fisher.learn.policy import load_policy, save_policy
from fisher.learn.runfiles import check_run_seed, from_dict, training_env_seed, write_log
from fisher.learn.sac import SAC, SACConfig
from fisher.sim.config import EnvConfig
from fisher.sim.waypoint_env import OBS_DIM, OBS_NAMES, WaypointBatch, WaypointConfig, tracking_observation

ALGORITHM = "rl-tracker"
POLICY_FILE = "rl_tracker.safetensors"
CHECKPOINT_FILE = "checkpoint.safetensors"
CHECKPOINT_KIND = "rl-tracker-training"
LOG_FIELDS = ("env_steps", "updates", "episodes", "wall_s", "eval_rms_m", "eval_rms_full_m", "eval_max_m",
              "train_reward", "critic_loss", "actor_loss", "alpha")


@dataclass(frozen=True)
class RLTrackerTrainConfig:
    """How the tracker is trained.  ``steps``: env transitions (all ``n_envs`` rows together).

    sac: SAC's settings (paper defaults; the tracker's MLPs default to 64 units, the
    task being a low-dimensional controller); task: the waypoint task.
    """

    steps: int = 400_000
    seed: int = 0
    n_envs: int = 8
    warmup_steps: int = 5_000
    updates_per_step: int = 2  # SAC steps per batch step: update-to-data ratio updates_per_step / n_envs
    buffer_capacity: int = 400_000
    eval_every: int = 20_000
    eval_episodes: int = 8
    eval_seed: int = 10_000  # evaluation episodes: seeds eval_seed .. eval_seed + eval_episodes - 1
    checkpoint_every: int = 50_000
    torch_threads: int = 1
    sac: SACConfig = field(default_factory=lambda: SACConfig(hidden=64))
    task: WaypointConfig = field(default_factory=WaypointConfig)

    def __post_init__(self):
        check_run_seed(self.seed, "RLTrackerTrainConfig")
        for name, low in (("steps", 1), ("n_envs", 1), ("warmup_steps", 1), ("updates_per_step", 0),
                          ("buffer_capacity", 1000), ("eval_every", 1), ("eval_episodes", 1), ("eval_seed", 0),
                          ("checkpoint_every", 1), ("torch_threads", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"RLTrackerTrainConfig.{name} must be an integer >= {low}, got {v!r}")
        if self.warmup_steps < self.n_envs:
            raise ValueError(f"RLTrackerTrainConfig.warmup_steps ({self.warmup_steps}) must be >= n_envs "
                             f"({self.n_envs}): the scaler is fitted on the warm-up data")

    def train_seed(self, episode: int) -> int:
        """Seed of the ``episode``-th training episode: far from the evaluation seeds."""
        return training_env_seed(self.seed, episode)

    def to_json(self) -> dict:
        """A JSON-ready dict (tuples as lists, as it reads back from a checkpoint)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_json(cls, doc: dict) -> "RLTrackerTrainConfig":
        return from_dict(cls, doc)


# ------------------------------------------------------------ evaluation
def evaluate_tracking(act, task: WaypointConfig, env_config: EnvConfig, seeds, transient_s: float = 5.0
                      ) -> dict[str, float]:
    """Fly ``act(obs (E, 19)) -> (E, 2)`` on the episodes ``seeds`` (all steps, one batch).

    Returns ``rms_m``: the RMS distance (m) to the waypoint over every episode and
    every state acted on after the first ``transient_s`` seconds (the approach from
    an off-reference start is left out, as in the sim2sim tracking figures),
    ``rms_full_m`` over all steps 0 .. T-1, and ``max_m``.  A row that leaves
    ``max_distance_m`` is flown on, so it counts in full.
    """
    seeds = list(seeds)
    batch = WaypointBatch(len(seeds), task, env_config)
    batch.reset_rows(range(len(seeds)), seeds)
    dist = np.empty((task.episode_steps, len(seeds)))
    obs = batch.observe()
    for k in range(task.episode_steps):
        dist[k] = batch.distance()
        obs, *_ = batch.step(act(obs))
    skip = min(int(round(transient_s / env_config.dt_s)), task.episode_steps - 1)
    return {"rms_m": float(np.sqrt(np.mean(dist[skip:] ** 2))), "rms_full_m": float(np.sqrt(np.mean(dist ** 2))),
            "max_m": float(dist.max())}


# ------------------------------------------------------------ training
class _Run:
    """Everything the training loop changes, so that a checkpoint can hold it all."""

    def __init__(self, cfg: RLTrackerTrainConfig, env_config: EnvConfig):
        self.cfg, self.env_config = cfg, env_config
        torch.manual_seed(cfg.seed)
        self.env = WaypointBatch(cfg.n_envs, cfg.task, env_config)
        low, high = self.env.action_low, self.env.action_high
        self.sac = SAC(1, OBS_DIM + 1, low, high, cfg.sac)  # + the (always 0) absorbing indicator
        self.replay = ReplayBuffer(cfg.buffer_capacity, 1, OBS_DIM, low, high, seed=cfg.seed)
        self.action_rng = np.random.default_rng(cfg.seed + 1)
        self.scaler: ObservationScaler | None = None
        self.episodes = 0
        self.env.reset_rows(range(cfg.n_envs), [cfg.train_seed(b) for b in range(cfg.n_envs)])
        self.episodes_started = cfg.n_envs
        self.env_steps = self.updates = 0
        self.wall_s = 0.0
        self.best_rms = float("inf")
        self.rows: list[dict] = []
        self.stats: dict[str, list[float]] = {}

    def _scaled(self, obs: torch.Tensor) -> torch.Tensor:
        return self.scaler(obs)

    def policy_act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        x = self._scaled(torch.from_numpy(with_indicator(obs))[None])  # (1, E, D + 1)
        return self.sac.act(x, deterministic=deterministic)[0].numpy().astype(np.float64)

    def step(self) -> None:
        cfg, env = self.cfg, self.env
        obs = env.observe()
        if self.env_steps < cfg.warmup_steps:
            actions = self.action_rng.uniform(env.action_low, env.action_high, (cfg.n_envs, 2))
        else:
            actions = self.policy_act(obs, deterministic=False)
        next_obs, rew, trunc, info = env.step(actions)
        self.replay.add(obs[:, None], info["applied_action"][:, None], next_obs[:, None], rew[:, None],
                        np.zeros(cfg.n_envs, dtype=bool))
        self.stats.setdefault("train_reward", []).append(float(rew.mean()))
        ended = np.flatnonzero(trunc)
        if len(ended):
            seeds = [cfg.train_seed(self.episodes_started + i) for i in range(len(ended))]
            env.reset_rows(ended, seeds)
            self.episodes_started += len(ended)
            self.episodes += len(ended)
        self.env_steps += cfg.n_envs
        if self.env_steps >= cfg.warmup_steps:
            if self.scaler is None:  # fitted once, on the warm-up transitions
                self.scaler = ObservationScaler.fit(self.replay.obs[:self.replay.size, 0, :-1])
            for _ in range(cfg.updates_per_step):
                b = self.replay.sample(cfg.sac.batch_size)
                b = dict(b, obs=self._scaled(b["obs"]), next_obs=self._scaled(b["next_obs"]))
                out = self.sac.update(b, b["env_reward"])
                self.updates += 1
                for k in ("critic_loss", "actor_loss", "alpha"):
                    self.stats.setdefault(k, []).append(out[k])

    def evaluate(self) -> dict:
        cfg = self.cfg
        # The actor's forward draws a sample even for the mean action: keep the training
        # stream untouched, so that a run's weights do not depend on when it was evaluated.
        # Evaluation episodes start as sim2sim does (on the waypoint, at rest): the score is
        # the tracking, not the approach from an off-reference start.
        task = dataclasses.replace(cfg.task, start_on_reference_p=1.0)
        with torch.random.fork_rng(devices=[]):
            ev = evaluate_tracking(lambda o: self.policy_act(o, deterministic=True), task, self.env_config,
                                   range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes))
        row = {"env_steps": self.env_steps, "updates": self.updates, "episodes": self.episodes,
               "wall_s": round(self.wall_s, 1), "eval_rms_m": ev["rms_m"], "eval_rms_full_m": ev["rms_full_m"],
               "eval_max_m": ev["max_m"]}
        for k in LOG_FIELDS[7:]:
            row[k] = float(np.mean(self.stats[k])) if self.stats.get(k) else float("nan")
        self.stats = {}
        self.rows.append(row)
        return row

    def policy_meta(self) -> dict:
        cfg, ec = self.cfg, self.env_config
        return {"algorithm": ALGORITHM, "n_agents": 1, "obs_dim": OBS_DIM, "obs_names": list(OBS_NAMES),
                "hidden": cfg.sac.hidden, "layers": cfg.sac.layers, "dt_s": ec.dt_s,
                "preview_steps": self.env.preview_steps, "obs_clip_m": cfg.task.obs_clip_m,
                "w_max_radps": ec.w_max_radps, "v_max_mps": ec.v_max_mps,
                "vehicle": dataclasses.asdict(ec.vehicle), "lowlevel": dataclasses.asdict(ec.lowlevel),
                "integrator": ec.integrator, "seed": cfg.seed, "env_steps": self.env_steps, "updates": self.updates,
                "eval_rms_m": self.rows[-1]["eval_rms_m"] if self.rows else None}

    # --- checkpoints ---
    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        arrays, opts = module_arrays("sac", self.sac), {}
        for name, opt in self.sac.optimizers().items():
            a, doc = optimizer_arrays(name, opt)
            arrays.update(a)
            opts[name] = doc
        arrays.update({f"replay/{k}": v for k, v in self.replay.state_arrays().items()})
        arrays.update({f"env/{k}": v for k, v in self.env.state_arrays().items()})
        arrays["torch_rng"] = torch.get_rng_state().numpy()
        if self.scaler is not None:
            arrays["scaler/mean"], arrays["scaler/std"] = self.scaler.mean.numpy(), self.scaler.std.numpy()
        meta = {"kind": CHECKPOINT_KIND, "config": self.cfg.to_json(), "env_config_dt_s": self.env_config.dt_s,
                "optimizers": opts,
                "rngs": {"replay": rng_state(self.replay.rng), "action": rng_state(self.action_rng)},
                "counters": {"env_steps": self.env_steps, "updates": self.updates, "episodes": self.episodes,
                             "episodes_started": self.episodes_started, "wall_s": self.wall_s},
                "best_rms": self.best_rms, "rows": self.rows, "stats": self.stats}
        return arrays, meta

    def restore(self, arrays: dict[str, np.ndarray], meta: dict, source: str) -> None:
        load_module("sac", self.sac, arrays, source)
        for name, opt in self.sac.optimizers().items():
            load_optimizer(name, opt, arrays, meta["optimizers"][name], source)
        self.replay.load_state_arrays({k[7:]: v for k, v in arrays.items() if k.startswith("replay/")})
        self.env.load_state_arrays({k[4:]: v for k, v in arrays.items() if k.startswith("env/")})
        torch.set_rng_state(torch.from_numpy(np.array(arrays["torch_rng"])))
        if "scaler/mean" in arrays:
            self.scaler = ObservationScaler(arrays["scaler/mean"], arrays["scaler/std"])
        set_rng_state(self.replay.rng, meta["rngs"]["replay"])
        set_rng_state(self.action_rng, meta["rngs"]["action"])
        c = meta["counters"]
        self.env_steps, self.updates, self.episodes = c["env_steps"], c["updates"], c["episodes"]
        self.episodes_started, self.wall_s = c["episodes_started"], c["wall_s"]
        self.best_rms, self.rows, self.stats = float(meta["best_rms"]), list(meta["rows"]), dict(meta["stats"])


def _write_log(rows: list[dict], path: Path) -> None:
    write_log(rows, path, LOG_FIELDS)


def train_rl_tracker(out, config: RLTrackerTrainConfig = RLTrackerTrainConfig(), env_config: EnvConfig | None = None,
                     resume: bool = False, progress: bool = True) -> Path:
    """Train the RL tracker into the folder ``out``; returns the path of its policy file.

    env_config: the sim2 vehicle, low-level loop, current, dt and action box (default:
    the tracking env's defaults).  With ``resume`` the run continues from
    ``out/checkpoint.safetensors`` (its config must equal ``config`` but for ``steps``,
    so a finished run can be extended) and reaches the
    weights an uninterrupted run reaches.  Torch runs on ``config.torch_threads``
    threads.
    """
    cfg = config
    env_config = EnvConfig() if env_config is None else env_config
    out = Path(out)
    if not resume and out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"run folder {str(out)!r} exists and is not empty; resume it or choose another")
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.torch_threads)
    run = _Run(cfg, env_config)
    if resume:
        arrays, meta = load_checkpoint(out / CHECKPOINT_FILE, CHECKPOINT_KIND)
        # Only the length may change: a finished run can be extended.
        stored, want = dict(meta["config"], steps=None), dict(cfg.to_json(), steps=None)
        if stored != want or meta["env_config_dt_s"] != env_config.dt_s:
            raise ValueError(f"{out / CHECKPOINT_FILE}: a run with another configuration; resume it with its own "
                             f"(stored: {meta['config']})")
        run.restore(arrays, meta, str(out / CHECKPOINT_FILE))
    bar = tqdm(total=cfg.steps, initial=min(run.env_steps, cfg.steps), desc="rl-tracker", unit="step",
               disable=not progress)
    policy_path = out / POLICY_FILE
    while run.env_steps < cfg.steps:
        t0 = time.perf_counter()
        before = run.env_steps
        run.step()
        run.wall_s += time.perf_counter() - t0
        bar.update(run.env_steps - before)
        if run.env_steps // cfg.eval_every > before // cfg.eval_every or run.env_steps >= cfg.steps:
            if run.scaler is None:  # still warming up: nothing to evaluate yet
                continue
            row = run.evaluate()
            bar.set_postfix(rms=f"{row['eval_rms_m']:.3f}", alpha=f"{row['alpha']:.3g}")
            if row["eval_rms_m"] < run.best_rms:
                run.best_rms = row["eval_rms_m"]
                save_policy(policy_path, run.sac.actor, run.scaler, run.policy_meta())
            _write_log(run.rows, out / "log.csv")
        if run.env_steps // cfg.checkpoint_every > before // cfg.checkpoint_every or run.env_steps >= cfg.steps:
            save_checkpoint(out / CHECKPOINT_FILE, *run.state())
    bar.close()
    if not policy_path.is_file():  # a run too short to evaluate still leaves a policy
        save_policy(policy_path, run.sac.actor, run.scaler or ObservationScaler(np.zeros(OBS_DIM), np.ones(OBS_DIM)),
                    run.policy_meta())
    return policy_path


# ------------------------------------------------------------ the tracker
class RLTracker:
    """The trained actor as a waypoint tracker for N AUVs (the WaypointTracker interface).

    Memoryless apart from the last reference velocity (for ``a_ref`` when it is not
    given).  ``lead_vel``/``lead_acc`` are the reference derivatives ``preview_steps``
    ahead (what Sim2SimPolicy passes with ``preview=True``); without them the
    current ones stand in.
    """

    def __init__(self, actor, scaler: ObservationScaler, meta: dict, name: str = ALGORITHM):
        self.actor, self.scaler, self.meta, self.name = actor.eval(), scaler, meta, name
        self.dt_s = float(meta["dt_s"])
        self.v_max_mps, self.w_max_radps = float(meta["v_max_mps"]), float(meta["w_max_radps"])
        self.preview_steps, self.obs_clip_m = int(meta["preview_steps"]), float(meta["obs_clip_m"])
        self._n = -1
        self._prev_v_ref = None

    @classmethod
    def load(cls, path=None) -> "RLTracker":
        """From a policy file written by :func:`train_rl_tracker` (None: the shipped one).

        ValueError, naming the file, for a file that is not a readable RL-tracker policy.
        """
        path = pretrained_tracker_path() if path is None else Path(path)
        if path.is_dir():
            path = path / POLICY_FILE
        policy = load_policy(path, name=ALGORITHM)
        meta = policy.meta
        if meta.get("algorithm") != ALGORITHM:
            raise ValueError(f"{path}: a {meta.get('algorithm')!r} policy, not an RL tracker ({ALGORITHM!r})")
        missing = [k for k in ("dt_s", "v_max_mps", "w_max_radps", "preview_steps", "obs_clip_m", "vehicle",
                               "lowlevel") if k not in meta]
        if missing or meta["obs_dim"] != OBS_DIM or meta["n_agents"] != 1 or meta.get("obs_names") != list(OBS_NAMES):
            raise ValueError(f"{path}: RL-tracker metadata lacks {missing} or has another observation "
                             f"({meta['obs_dim']} features {meta.get('obs_names')}, N = {meta['n_agents']}; this "
                             f"fisher reads {OBS_DIM} features {list(OBS_NAMES)}, N = 1)")
        return cls(policy.actor, policy.scaler, meta, name=f"{ALGORITHM}:{path.stem}")

    @classmethod
    def for_env(cls, env, path=None) -> "RLTracker":
        """:meth:`load`, checked against a sim2 env: same dt, action box, vehicle and low-level loop."""
        tracker = cls.load(path)
        tracker.check_env(env)
        return tracker

    def check_env(self, env) -> None:
        """ValueError unless the env's dt, action box, vehicle and low-level loop are the trained ones."""
        c, m = env.config, self.meta
        got = {"dt_s": c.dt_s, "v_max_mps": c.v_max_mps, "w_max_radps": c.w_max_radps,
               "vehicle": dataclasses.asdict(c.vehicle), "lowlevel": dataclasses.asdict(c.lowlevel)}
        bad = [k for k, v in got.items() if (m[k] != v if isinstance(v, dict) else not np.isclose(m[k], v))]
        if bad:
            raise ValueError(f"RL tracker {self.name!r} was trained for another sim2 setup: "
                             + "; ".join(f"{k} trained {m[k]!r}, env {got[k]!r}" for k in bad)
                             + " (train one for this env with fisher.learn.rl_tracker.train_rl_tracker)")

    def reset(self, n_agents: int, heading_rad=None) -> None:
        """Forget the last reference; ``heading_rad`` is accepted for the WaypointTracker interface (unused)."""
        self._n = int(n_agents)
        self._prev_v_ref = None

    @torch.no_grad()
    def act(self, auv_state, auv_vel_xy, p_ref, v_ref, a_ref=None, lead_vel=None, lead_acc=None) -> np.ndarray:
        """Commands (N, 2) [v_des_mps, w_des_radps] inside the action box (the actor's mean action).

        auv_state (N, 6) [x, y, psi, u, v, r] (u, v through the water); auv_vel_xy (N, 2)
        over ground; p_ref, v_ref, a_ref (N, 2) the reference's position (m), velocity
        (m/s) and acceleration (m/s^2), world frame.  Without a_ref it is the backward
        difference of successive v_ref.
        """
        s = np.asarray(auv_state, float)
        v_ref = np.asarray(v_ref, float)
        if len(s) != self._n:
            self.reset(len(s))
        if a_ref is None:
            a_ref = np.zeros_like(v_ref) if self._prev_v_ref is None else (v_ref - self._prev_v_ref) / self.dt_s
        self._prev_v_ref = v_ref.copy()
        if lead_vel is None or lead_acc is None:
            lead_vel, lead_acc = v_ref, a_ref
        obs = tracking_observation(s, auv_vel_xy, p_ref, v_ref, a_ref, lead_vel, lead_acc, self.obs_clip_m,
                                   self.w_max_radps)
        x = self.scaler(torch.from_numpy(with_indicator(obs))[None])  # (1, N, D + 1): N rows of one actor
        with torch.random.fork_rng(devices=[]):  # the forward's unused sample must not move the caller's RNG
            _, _, mean = self.actor(x)
        # The squashed mean is in the box up to float32 rounding; clip so callers get it exactly.
        return np.clip(mean[0].numpy().astype(np.float64), [0.0, -self.w_max_radps], [self.v_max_mps, self.w_max_radps])


def pretrained_tracker_path() -> Path:
    """The shipped RL tracker's file (``fisher/learn/pretrained/rl_tracker.safetensors``)."""
    return Path(str(resources.files("fisher.learn") / "pretrained" / POLICY_FILE))


def pretrained_tracker(env=None) -> RLTracker:
    """The shipped RL tracker (checked against ``env`` when one is given)."""
    return RLTracker.load() if env is None else RLTracker.for_env(env)


def make_rl_tracker(spec: str = "rl", env=None) -> RLTracker:
    """An RL tracker from a spec: "rl" (the shipped one) or "rl:PATH" (a policy file or run folder).

    Checked against ``env`` when one is given.  (The LQR tracker lives in
    fisher.experts, which this layer does not import: "lqr" is Sim2SimPolicy's
    default, ``tracker=None``.)
    """
    name, sep, arg = str(spec).partition(":")
    if name != "rl" or (sep and not arg):
        raise ValueError(f"RL tracker spec must be 'rl' or 'rl:PATH', got {spec!r}")
    tracker = RLTracker.load(arg or None)
    if env is not None:
        tracker.check_env(env)
    return tracker


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m fisher.learn.rl_tracker",
                                description="Train the RL sim2sim waypoint tracker (SAC on fisher.sim.waypoint_env).")
    d = RLTrackerTrainConfig()
    p.add_argument("--out", required=True, help="run folder (log.csv, rl_tracker.safetensors, checkpoint)")
    p.add_argument("--steps", type=int, default=d.steps, help="env transitions to train for")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--n-envs", type=int, default=d.n_envs)
    p.add_argument("--updates-per-step", type=int, default=d.updates_per_step)
    p.add_argument("--warmup-steps", type=int, default=d.warmup_steps)
    p.add_argument("--hidden", type=int, default=d.sac.hidden)
    p.add_argument("--eval-every", type=int, default=d.eval_every)
    p.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every)
    p.add_argument("--threads", type=int, default=d.torch_threads, help="torch threads")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    a = p.parse_args(argv)
    cfg = RLTrackerTrainConfig(steps=a.steps, seed=a.seed, n_envs=a.n_envs, updates_per_step=a.updates_per_step,
                               warmup_steps=a.warmup_steps, eval_every=a.eval_every,
                               checkpoint_every=a.checkpoint_every, torch_threads=a.threads,
                               sac=SACConfig(hidden=a.hidden))
    path = train_rl_tracker(a.out, cfg, resume=a.resume)
    print(f"policy: {path}")


if __name__ == "__main__":
    main()
