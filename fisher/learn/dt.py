"""Decision Transformer (Chen et al. 2021), the return-conditioned baseline of stage 2.

Tokens (R_j, s_j, a_j) for the K steps of a window, R_j the return-to-go
sum_{t' >= j} r_{t'} of the AUV's own reward (the ``setting`` of the
dataset's rewards, divided by ``return_scale``), s_j the standardised
observation, a_j the action normalised to [-1, 1] on the env's box.  Each
step's three tokens share a learned timestep embedding (the absolute step in
the episode, clamped to ``max_timestep``), and a_j is predicted (tanh, then
mapped onto the box) from the output at s_j; every valid position of the
window is trained (Chen et al.), the padding masked out of the loss.

Like :mod:`fisher.learn.maigdt`, one model is shared by the N AUVs with the
AUV index as an input (a learned embedding on every token), on the same
:class:`~fisher.learn.buffers.TrajectoryWindows` batches (right-padded
windows, so the causal :class:`~fisher.learn.gpt.GPT` needs no padding mask).

At execution (:class:`DTPolicy`) R starts at a target return and drops by
each step's reward, which the policy computes from the env's reward terms of
the step just taken (the protocol's ``act`` sees no rewards).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from fisher.learn.buffers import ObservationScaler
from fisher.learn.checkpoint import load_checkpoint, module_arrays, save_checkpoint
from fisher.learn.gpt import GPT
from fisher.learn.sequence_model import SequenceLearner, SequenceModel, load_sequence_model
from fisher.sim.names import REWARD_SETTINGS
from fisher.sim.reward import reward_from_terms
from fisher.table1 import CONTEXT_K, LR_MAIGDT

KIND = "dt"


@dataclass(frozen=True)
class DTConfig:
    """MAIGDT's transformer settings, for a like-for-like baseline (K = 20, 3 layers, 1 head,
    128-dim embeddings, dropout 0.1, AdamW lr 1e-4 and weight decay 1e-4, batch 64, clip 0.25),
    plus DT's own: the return scale, the largest timestep embedded and the reward setting."""

    context: int = CONTEXT_K
    layers: int = 3
    heads: int = 1
    embed: int = 128
    dropout: float = 0.1
    lr: float = LR_MAIGDT
    weight_decay: float = 1e-4
    batch_size: int = 64
    grad_clip: float = 0.25
    return_scale: float = 100.0  # returns of a scenario-1 episode are O(-10 .. -1000): keep R / scale O(1)
    max_timestep: int = 4096  # steps of 0.08 s: 5.5 min; later steps share the last embedding
    setting: str = "cooperative"

    def __post_init__(self):
        checks = [("context", self.context >= 1, ">= 1"), ("layers", self.layers >= 1, ">= 1"),
                  ("heads", self.heads >= 1, ">= 1"),
                  ("embed", self.embed >= 1 and self.embed % self.heads == 0, ">= 1 and a multiple of heads"),
                  ("dropout", 0.0 <= self.dropout < 1.0, "in [0, 1)"), ("lr", self.lr > 0, "> 0"),
                  ("weight_decay", self.weight_decay >= 0, ">= 0"), ("batch_size", self.batch_size >= 1, ">= 1"),
                  ("grad_clip", self.grad_clip > 0, "> 0"), ("return_scale", self.return_scale > 0, "> 0"),
                  ("max_timestep", self.max_timestep >= 1, ">= 1"),
                  ("setting", self.setting in REWARD_SETTINGS, f"one of {REWARD_SETTINGS}")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"DTConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


class DecisionTransformer(SequenceModel):
    """Return-conditioned policy shared by N AUVs.

    Shapes: returns_to_go (B, L) in reward units (unscaled), states (B, L, D), actions (B, L, 2)
    in the env's units, timesteps (B, L) int64, agent (B,); L <= K.
    """

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler,
                 config: DTConfig = DTConfig()):
        super().__init__(n_agents, obs_dim, action_low, action_high, scaler)
        self.config = config
        E = config.embed
        self.emb_return = nn.Linear(1, E)
        self.emb_state = nn.Linear(obs_dim, E)
        self.emb_action = nn.Linear(2, E)
        self.emb_time = nn.Embedding(config.max_timestep + 1, E)
        self.agent_emb = nn.Embedding(n_agents, E)
        self.emb_ln = nn.LayerNorm(E)
        self.gpt = GPT(E, config.layers, config.heads, config.dropout)
        self.action_head = nn.Linear(E, 2)
        self.opt = torch.optim.AdamW(self.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        self.updates = 0

    def forward(self, returns_to_go, states, actions, timesteps, agent) -> torch.Tensor:
        """Predicted actions (B, L, 2) in the env's units; row j reads steps 0 .. j (a_j excluded)."""
        B, L, _ = states.shape
        if not 1 <= L <= self.config.context:
            raise ValueError(f"DT context of {L} steps; the model takes 1 .. {self.config.context}")
        t = self.emb_time(timesteps.clamp(0, self.config.max_timestep)) + self.agent_emb(agent)[:, None]
        r = self.emb_return(returns_to_go[..., None] / self.config.return_scale) + t
        s = self.emb_state(self.scale_obs(states)) + t
        a = self.emb_action(self.normalise_action(actions)) + t
        tokens = torch.stack([r, s, a], dim=2).reshape(B, 3 * L, -1)[:, :-1]  # a_{L-1} is never an input
        h = self.gpt(self.emb_ln(tokens))
        return self.action_from_unit(torch.tanh(self.action_head(h[:, 1::3])))  # outputs at the s tokens

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Action MSE over the valid positions of the windows, in normalised units."""
        pred = self(batch["returns_to_go"], batch["states"], batch["history_actions"], batch["timesteps"],
                    batch["agent"])
        err = (self.normalise_action(pred) - self.normalise_action(batch["actions"])).pow(2).mean(dim=-1)
        m = batch["mask"].to(err.dtype)
        return (err * m).sum() / m.sum()

    def loss_terms(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        loss = self.loss(batch)
        return {"loss": loss, "action_mse": loss}


class DTPolicy:
    """The DT policy of N AUVs with a target return (per AUV, in reward units) (the policy protocol).

    At step t the context is the last L = min(t + 1, K) observations, the actions taken before
    them and the returns-to-go R_t = R_0 - sum_{t' < t} r_{t'}, r the AUV's reward of the model's
    setting computed from the env's reward terms of the last step.
    """

    def __init__(self, model: DecisionTransformer, target_return, name: str = "dt"):
        self.model, self.name = model.eval(), name
        self.target = np.broadcast_to(np.asarray(target_return, np.float32), (model.n_agents,)).copy()
        self._agents = torch.arange(model.n_agents)
        self.env = None
        self.reset(None)

    def check_env(self, env) -> None:
        """ValueError unless the env has the model's N and observation size."""
        from fisher.learn.policy import check_fits_env
        check_fits_env(self.name, self.model.n_agents, self.model.obs_dim, env)

    def reset(self, env) -> None:
        if env is not None:
            self.check_env(env)
        self.env, self.t = env, 0
        self._R = self.target.copy()
        self._states, self._actions, self._returns = [], [], []

    def _last_reward(self) -> np.ndarray:
        """(N,) the reward of the step just taken (0 without an env, e.g. in tests of the model)."""
        if self.env is None:
            return np.zeros(self.model.n_agents, np.float32)
        terms = np.asarray(self.env.batch.terms[0])  # (N, 4) raw terms of the last step
        return reward_from_terms(terms, self.model.config.setting, self.model.n_agents,
                                 self.env.config.reward).astype(np.float32)

    @torch.no_grad()
    def act(self, obs: np.ndarray, world=None) -> np.ndarray:
        """Actions (N, 2) [v_mps, w_radps] for observations (N, D); ``world`` is not read."""
        last = self._last_reward()[None] if self.t > 0 else None
        return self.act_batch(np.asarray(obs)[None], last)[0]

    @torch.no_grad()
    def act_batch(self, obs: np.ndarray, last_rewards=None) -> np.ndarray:
        """Actions (E, N, 2) for observations (E, N, D) of E episodes stepped together;
        ``last_rewards`` (E, N): each AUV's reward of the model's setting for the step just taken
        (needed at every step but the first; the returns-to-go drop by it)."""
        K, n = self.model.config.context, self.model.n_agents
        obs = np.asarray(obs, np.float32)
        E = obs.shape[0]
        if self.t > 0:
            if last_rewards is None:
                raise ValueError("DTPolicy.act_batch: the rewards of the last step are needed after step 0")
            self._R = self._R - np.asarray(last_rewards, np.float32)
        self._R = np.broadcast_to(self._R, (E, n)).astype(np.float32)
        self._states = (self._states + [obs])[-K:]
        self._returns = (self._returns + [self._R.copy()])[-K:]
        L = len(self._states)
        past = self._actions[-(L - 1):] if L > 1 else []
        actions = np.stack(past + [np.zeros((E, n, 2), np.float32)], axis=2).reshape(E * n, L, 2)
        steps = torch.arange(self.t - L + 1, self.t + 1).expand(E * n, L)
        a = self.model(torch.from_numpy(np.stack(self._returns, axis=2).reshape(E * n, L)),
                       torch.from_numpy(np.stack(self._states, axis=2).reshape(E * n, L, -1)),
                       torch.from_numpy(actions), steps, self._agents.repeat(E))[:, -1].numpy().reshape(E, n, 2)
        self._actions = (self._actions + [a.astype(np.float32)])[-K:]
        self.t += 1
        return a.astype(np.float64)


class _BatchDTActor:
    """The batched evaluation actor of :class:`DTPolicy` (:func:`fisher.learn.evaluate.batch_returns`):
    ``observe`` turns the env's raw reward terms of each step into the rewards ``act_batch`` needs."""

    def __init__(self, policy: DTPolicy):
        self.policy, self._last = policy, None

    def observe(self, reward_terms, reward_config) -> None:
        """reward_terms (E, N, 4) of the step just taken, with the env's RewardConfig."""
        m = self.policy.model
        self._last = reward_from_terms(reward_terms, m.config.setting, m.n_agents, reward_config).astype(np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.policy.act_batch(obs, self._last)


def save_dt(path, model: DecisionTransformer, meta: dict | None = None) -> Path:
    """Write the model's weights, scaler, action box and config to ``path`` atomically."""
    doc = dict(meta or {}, kind=KIND, n_agents=model.n_agents, obs_dim=model.obs_dim,
               config=dataclasses.asdict(model.config), updates=model.updates)
    return save_checkpoint(path, module_arrays("model", model), doc)


def load_dt(path) -> DecisionTransformer:
    """The model of a :func:`save_dt` file, in eval mode; ValueError, naming the file, if it does not fit."""
    return load_sequence_model(path, KIND, "DT", DTConfig, DecisionTransformer)[0]


def load_dt_policy(path, name: str = "dt") -> DTPolicy:
    """The :class:`DTPolicy` of a policy file (or of a run folder holding ``policy.safetensors``) with
    the target return stored in it (what ``dt:RUN`` runs)."""
    from fisher.learn.policy import POLICY_FILE
    path = Path(path)
    if path.is_dir():
        path = path / POLICY_FILE
    model = load_dt(path)
    _, meta = load_checkpoint(path, KIND)
    if "target_return" not in meta:
        raise ValueError(f"{path}: the DT file carries no target return")
    return DTPolicy(model, np.asarray(meta["target_return"], np.float32), name=name)


# --------------------------------------------------------------------------------------------------
# The offline learner of ``fisher train dt`` (fisher.learn.offline's interface).


def target_return(datasets, scenario: str, setting: str = "cooperative") -> tuple[np.ndarray, dict]:
    """DT's target return (N,) per AUV, in reward units: the returns (the ``setting``'s reward,
    undiscounted, over the episode's own steps) of the best episode of the datasets.

    Best: among the episodes of the datasets of the evaluation ``scenario`` (all episodes if none
    is of it), those that ran to the time limit first (an episode cut short by a collision sums
    fewer penalties and would look better), then the highest return averaged over the AUVs.
    Returns (target, source) with source a JSON dict saying which episode it is."""
    from fisher.sim.names import REWARD_SETTINGS
    k = REWARD_SETTINGS.index(setting)
    same = [d for d, ds in enumerate(datasets) if ds.metadata["scenario"] == scenario]
    best = None
    for d in same or range(len(datasets)):
        for e, rec in enumerate(datasets[d].episodes):
            ret = np.asarray(rec.extras["rewards_all_settings"][:, k], np.float64).sum(axis=0)  # (N,)
            key = (not rec.terminated, float(ret.mean()))
            if best is None or key > best[0]:
                best = (key, ret, {"dataset": d, "episode": e, "scenario": datasets[d].metadata["scenario"],
                                   "seed": int(rec.seed), "steps": int(rec.n_steps),
                                   "terminated": bool(rec.terminated)})
    _, ret, source = best
    return ret.astype(np.float32), dict(source, setting=setting, target_return=[float(x) for x in ret])


class DTLearner(SequenceLearner):
    """The Decision Transformer as an offline learner of :mod:`fisher.learn.offline` (``fisher train dt``).

    Holds the shared :class:`DecisionTransformer` and, as a buffer, the target return (N,) of
    :func:`target_return`, from which every evaluation episode starts (written into the policy file).
    """

    algorithm = "dt"
    LOG_FIELDS = ("action_mse", "grad_norm")

    def __init__(self, model: DecisionTransformer, target, source: dict):
        super().__init__()
        self.model, self.config, self.source = model, model.config, dict(source)
        self.register_buffer("target_return", torch.as_tensor(np.asarray(target, np.float32)))

    @classmethod
    def from_datasets(cls, config: DTConfig, datasets, n_agents: int, obs_dim: int, action_low, action_high,
                      scenario: str) -> "DTLearner":
        """A fresh model, its scaler fitted on every state of ``datasets``, its target return theirs."""
        from fisher.learn.buffers import dataset_scaler
        target, source = target_return(datasets, scenario, config.setting)
        model = DecisionTransformer(n_agents, obs_dim, action_low, action_high, dataset_scaler(datasets), config)
        return cls(model, target, source)

    def make_sampler(self, datasets, seed: int):
        from fisher.learn.buffers import TrajectoryWindows
        return TrajectoryWindows(datasets, context=self.config.context, setting=self.config.setting, seed=seed)

    def summary(self) -> dict:
        """What the learner took from the data: the target return and its episode."""
        return {"target_return": self.source}

    def evaluation_actor(self):
        """The batched actor of one batch of evaluation episodes: a fresh :class:`DTPolicy` at the
        target return, its return-to-go lowered by the rewards ``observe`` is told."""
        return _BatchDTActor(DTPolicy(self.model, self.target_return.numpy()))

    def save_policy(self, path, meta: dict) -> Path:
        """The model with its target return (what ``dt:RUN`` loads)."""
        return save_dt(path, self.model, dict(meta, algorithm=self.algorithm,
                                              target_return=[float(x) for x in self.target_return]))
