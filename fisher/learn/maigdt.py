"""MAIGDT: multi-agent independent generalised decision transformer (Section IV-D, Algorithm 2).

Two causal transformers (:class:`~fisher.learn.gpt.GPT`), trained end to end
on the action MSE:

* the hindsight encoder Phi.  It reads the next K states s_t .. s_{t+K-1} of a
  trajectory in reverse order (s_{t+K-1} first), runs causal attention on that
  sequence and flips its outputs back to forward time, so the output at
  forward offset k depends on s_{t+k} .. s_{t+K-1} only (anti-causal).  The
  output at offset 0, projected to ``z_dim``, is z_t: it summarises exactly
  s_t .. s_{t+K-1}.  Near an episode's end the window holds H < K states;
  only those H are reversed (the padding stays after them, where causal
  attention never looks), and each state's positional embedding is its
  forward offset k, so s_{t+k} is embedded alike whatever H is.
* the policy.  Tokens [z_t, s_{t-L+1}, a_{t-L+1}, ..., s_{t-1}, a_{t-1}, s_t],
  L = min(t + 1, K) the live history, and a_t is read off the output at s_t.

Alignment (SPEC.md, "MAIGDT windows").  In training, a window whose current
step is t (:class:`~fisher.learn.buffers.TrajectoryWindows`) gives the
policy the L steps ending at t and Phi the hindsight window s_t .. s_{t+K-1}
of the same episode; the loss is the action at t.  At execution step t
(:class:`MAIGDTPolicy`) the policy gets the live episode's last L steps and
Phi the demonstration's s_t .. s_{t+K-1}, cut by the same function
(:func:`~fisher.learn.buffers.hindsight_window`).  Only the current step is
trained, because z_t is aligned with t alone: an earlier position of the
window would be conditioned on a z from its future's future, which
execution never shows it.

One shared model for all AUVs, with the AUV index as an input (a learned
embedding added to every token of both transformers).  Why: each AUV's
model would see 1/N of the data; execution stays decentralised all the
same (AUV i reads only its own observations, its own actions and its own
states in the demonstration); the index lets the model specialise per role
(the observation is ordered by AUV); and the N AUVs are served by one
batched forward pass per control step.

Observations are standardised with an
:class:`~fisher.learn.buffers.ObservationScaler` fitted on the dataset;
actions are normalised to [-1, 1] on the env's action box for the tokens and
the loss, and the policy's tanh output is mapped back onto the box.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from fisher.learn.buffers import ObservationScaler, check_correction_weight, demonstration_step, hindsight_window
from fisher.learn.checkpoint import module_arrays, save_checkpoint
from fisher.learn.gpt import GPT
from fisher.learn.sequence_model import SequenceLearner, SequenceModel, load_sequence_model
from fisher.table1 import CONTEXT_K, LR_MAIGDT

KIND = "maigdt"
# MAIGDTConfig fields a model file may lack (they read as their defaults)
ADDED_TRAINING_FIELDS = {"history_weight", "action_tokens"}


@dataclass(frozen=True)
class MAIGDTConfig:
    """The GDT reference's defaults (SPEC.md): K = 20, 3 layers, 1 head, 128-dim embeddings,
    z of 16 dims, dropout 0.1, AdamW lr 1e-4 and weight decay 1e-4, batch 64, gradient clip
    0.25 (on the global norm).  Policy and encoder have the same sizes.

    ``history_weight`` (not in the paper; 0 trains the current step only): the weight of an
    auxiliary MSE on the window's earlier positions, each predicted from the window's z_t (the
    future of t, not of that position) and its own shorter history.  Execution never reads those
    outputs; the term only gives the shared weights up to K times as many action labels per window.

    ``action_tokens`` (the paper: True): whether the policy's history holds the past actions.
    False drops them, tokens [z, s_{t-L+1}, ..., s_t]: with smooth expert actions the past
    action alone predicts the next one well, and a policy that leans on it follows its own
    past instead of the observations once its episode leaves the data (results/README.md,
    the Table II diagnosis)."""

    context: int = CONTEXT_K
    layers: int = 3
    heads: int = 1
    embed: int = 128
    z_dim: int = 16
    dropout: float = 0.1
    lr: float = LR_MAIGDT
    weight_decay: float = 1e-4
    batch_size: int = 64
    grad_clip: float = 0.25
    history_weight: float = 0.0
    action_tokens: bool = True

    def __post_init__(self):
        checks = [("context", self.context >= 1, ">= 1"), ("layers", self.layers >= 1, ">= 1"),
                  ("heads", self.heads >= 1, ">= 1"),
                  ("embed", self.embed >= 1 and self.embed % self.heads == 0, ">= 1 and a multiple of heads"),
                  ("z_dim", self.z_dim >= 1, ">= 1"), ("dropout", 0.0 <= self.dropout < 1.0, "in [0, 1)"),
                  ("lr", self.lr > 0, "> 0"), ("weight_decay", self.weight_decay >= 0, ">= 0"),
                  ("batch_size", self.batch_size >= 1, ">= 1"), ("grad_clip", self.grad_clip > 0, "> 0"),
                  ("history_weight", math.isfinite(self.history_weight) and self.history_weight >= 0,
                   "a finite number >= 0"), ("action_tokens", isinstance(self.action_tokens, bool), "True or False")]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"MAIGDTConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


class MAIGDT(SequenceModel):
    """Hindsight encoder Phi and policy transformer of one model shared by the N AUVs.

    Shapes (B windows, K context, D observation size): hindsight (B, K, D) forward in time
    with hindsight_mask (B, K); states (B, L, D), actions (B, L, 2) in the env's units; agent (B,).
    """

    def __init__(self, n_agents: int, obs_dim: int, action_low, action_high, scaler: ObservationScaler,
                 config: MAIGDTConfig = MAIGDTConfig()):
        super().__init__(n_agents, obs_dim, action_low, action_high, scaler)
        self.config = config
        E, K = config.embed, config.context
        # Phi: state embedding, forward-offset position, AUV index, causal trunk, z head.
        self.enc_state = nn.Linear(obs_dim, E)
        self.enc_pos = nn.Embedding(K, E)
        self.enc_agent = nn.Embedding(n_agents, E)
        self.enc_gpt = GPT(E, config.layers, config.heads, config.dropout)
        self.enc_head = nn.Linear(E, config.z_dim)
        # Policy: one linear embedding per token type; steps share a position, z has its own.
        self.emb_z = nn.Linear(config.z_dim, E)
        self.emb_state = nn.Linear(obs_dim, E)
        self.emb_action = nn.Linear(2, E) if config.action_tokens else None
        self.pos = nn.Embedding(K, E)
        self.z_pos = nn.Parameter(torch.zeros(E))
        self.agent_emb = nn.Embedding(n_agents, E)
        self.emb_ln = nn.LayerNorm(E)
        self.gpt = GPT(E, config.layers, config.heads, config.dropout)
        self.action_head = nn.Linear(E, 2)
        self.opt = torch.optim.AdamW(self.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        self.updates = 0

    # ----------------------------------------------------------------------------- encoder Phi
    def encode_all(self, hindsight: torch.Tensor, hindsight_mask: torch.Tensor, agent: torch.Tensor) -> torch.Tensor:
        """Phi's outputs in forward time, (B, K, z_dim): row k depends on s_{t+k} .. s_{t+H-1} only
        (H = valid rows of the window); rows k >= H are padding (zeros)."""
        B, K, _ = hindsight.shape
        H = hindsight_mask.sum(dim=1).long()  # (B,) >= 1
        if bool((H < 1).any()) or K > self.config.context:
            raise ValueError(f"hindsight windows need 1 .. {self.config.context} valid states each")
        j = torch.arange(K, device=hindsight.device).expand(B, K)
        valid = j < H[:, None]
        # Reverse the H valid rows only: reversed[j] = s_{t+H-1-j}; padding keeps its place at the end.
        src = torch.where(valid, H[:, None] - 1 - j, j)
        rev = torch.gather(hindsight, 1, src[..., None].expand_as(hindsight))
        offset = torch.where(valid, src, torch.zeros_like(src))  # forward offset k of each reversed token
        x = self.enc_state(self.scale_obs(rev)) + self.enc_pos(offset) + self.enc_agent(agent)[:, None]
        y = self.enc_head(self.enc_gpt(x))  # (B, K, z): causal in reversed time = anti-causal in forward time
        # Flip back: forward row k is reversed row H-1-k (the same gather: the map is its own inverse).
        out = torch.gather(y, 1, src[..., None].expand_as(y))
        return out * valid[..., None]

    def encode(self, hindsight: torch.Tensor, hindsight_mask: torch.Tensor, agent: torch.Tensor) -> torch.Tensor:
        """z_t (B, z_dim) of the windows s_t .. s_{t+K-1}: Phi's output at forward offset 0."""
        return self.encode_all(hindsight, hindsight_mask, agent)[:, 0]

    # ----------------------------------------------------------------------------- policy
    def policy(self, z: torch.Tensor, states: torch.Tensor, actions: torch.Tensor, agent: torch.Tensor,
               last_only: bool = False) -> torch.Tensor:
        """Predicted actions (B, L, 2) in the env's units, row j from z and steps 0 .. j (states 0 .. j,
        actions 0 .. j-1): tokens [z, s_0, a_0, ..., s_{L-1}] (a_{L-1} is never read); without
        ``action_tokens``, [z, s_0, ..., s_{L-1}] and ``actions`` unread.
        ``last_only``: row L - 1 alone, (B, 1, 2), for less work at execution."""
        B, L, _ = states.shape
        if L > self.config.context or L < 1:
            raise ValueError(f"policy context of {L} steps; the model takes 1 .. {self.config.context}")
        pos = self.pos(torch.arange(L, device=states.device))  # (L, E)
        ag = self.agent_emb(agent)[:, None]  # (B, 1, E)
        s = self.emb_state(self.scale_obs(states)) + pos + ag
        if self.config.action_tokens:
            a = self.emb_action(self.normalise_action(actions)) + pos + ag
            steps = torch.stack([s, a], dim=2).reshape(B, 2 * L, -1)[:, :-1]  # s_0, a_0, ..., s_{L-1}
        else:
            steps = s
        zt = (self.emb_z(z) + self.z_pos)[:, None] + ag
        h = self.gpt(self.emb_ln(torch.cat([zt, steps], dim=1)), last_only=last_only)
        # the outputs at the s tokens (the last token is s_{L-1})
        h = h if last_only else h[:, 1::2] if self.config.action_tokens else h[:, 1:]
        return self.action_from_unit(torch.tanh(self.action_head(h)))

    def loss_terms(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``action_mse``: the MSE at the current step, in normalised units (the box mapped to
        [-1, 1]^2); ``loss``: it plus ``history_weight`` times the MSE at the earlier positions."""
        B = len(batch["length"])
        rows, cur = torch.arange(B), batch["length"] - 1
        z = self.encode(batch["hindsight"], batch["hindsight_mask"], batch["agent"])
        pred = self.normalise_action(self.policy(z, batch["states"], batch["history_actions"], batch["agent"]))
        target = self.normalise_action(batch["actions"])
        current = F.mse_loss(pred[rows, cur], target[rows, cur])
        if self.config.history_weight == 0.0:
            return {"loss": current, "action_mse": current}
        j = torch.arange(pred.shape[1], device=pred.device)
        earlier = (j[None] < cur[:, None]).to(pred.dtype)  # (B, L): the valid positions before the current one
        err = ((pred - target) ** 2).mean(dim=-1)
        history = (err * earlier).sum() / earlier.sum().clamp(min=1.0)
        return {"loss": current + self.config.history_weight * history, "action_mse": current}

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The action MSE at the current step (the output execution reads), in normalised units."""
        return self.loss_terms(batch)["action_mse"]


# --------------------------------------------------------------------------------------------------
# Execution with a one-shot demonstration.


def demonstration_observations(demonstration) -> np.ndarray:
    """(T+1, N, D) float32 from an EpisodeRecord (its extras["observations"]) or an array."""
    obs = demonstration.extras.get("observations") if hasattr(demonstration, "extras") else demonstration
    if obs is None:
        raise ValueError("demonstration: the record has no extras['observations'] (record with observations)")
    obs = np.asarray(obs, np.float32)
    if obs.ndim != 3 or len(obs) < 2 or not np.all(np.isfinite(obs)):
        raise ValueError(f"demonstration observations must be finite (T+1, N, D) with T >= 1, got {obs.shape}")
    return obs


class MAIGDTPolicy:
    """The MAIGDT policy of N AUVs conditioned on one demonstration (the policy protocol).

    At control step t (0 after ``reset``) AUV i's z_t is Phi of the demonstration's
    s^i_t .. s^i_{t+K-1} (padded near the demonstration's end; past its last
    step, t is held at T_demo - 1, the last window training ever shows), and
    its action is the policy's output for z_t and the live episode's last
    L = min(t + 1, K) observations and the actions taken before them.
    z_t of every step is computed once, when the policy is built (the
    demonstration is fixed before the mission), so a control step is one
    batched pass of the policy transformer for all N AUVs (no key-value
    cache: z_t and the sliding window change every earlier token each step).
    """

    def __init__(self, model: MAIGDT, demonstration, name: str = "maigdt"):
        self.model, self.name = model.eval(), name
        self.demo = demonstration_observations(demonstration)
        if self.demo.shape[1:] != (model.n_agents, model.obs_dim):
            raise ValueError(f"demonstration has {self.demo.shape[1]} AUVs with observations of size "
                             f"{self.demo.shape[2]}; the model is for {model.n_agents} AUVs, size {model.obs_dim}")
        self._agents = torch.arange(model.n_agents)
        self._z = self._encode_demonstration()
        self.reset(None)

    @torch.no_grad()
    def _encode_demonstration(self, chunk: int = 256) -> torch.Tensor:
        """z_t (T_demo, N, z_dim) for every step of the demonstration, computed once.

        z_t depends only on the demonstration and the weights, so it is taken out of the
        control loop: a control step then costs one pass of the policy transformer."""
        steps = len(self.demo) - 1
        n = self.model.n_agents
        out = []
        for start in range(0, steps, chunk):
            ts = range(start, min(start + chunk, steps))
            h, m = zip(*(self.hindsight(t) for t in ts))  # each (N, K, D), (N, K)
            agents = self._agents.repeat(len(ts))
            z = self.model.encode(torch.cat(h), torch.cat(m), agents)  # (len(ts) N, z)
            out.append(z.view(len(ts), n, -1))
        return torch.cat(out)

    @property
    def n_agents(self) -> int:
        return self.model.n_agents

    @property
    def meta(self) -> dict:
        """What the policy is for, as the other learned policies' ``meta``."""
        return {"algorithm": "maigdt", "n_agents": self.model.n_agents, "obs_dim": self.model.obs_dim,
                "demonstration_steps": len(self.demo) - 1}

    def z(self, t: int) -> torch.Tensor:
        """(N, z_dim) the z of control step t (held at the demonstration's last window past its end)."""
        return self._z[min(t, len(self._z) - 1)]

    def check_env(self, env) -> None:
        """ValueError unless the env has the model's N and observation size."""
        from fisher.learn.policy import check_fits_env
        check_fits_env(self.name, self.model.n_agents, self.model.obs_dim, env)

    def reset(self, env) -> None:
        if env is not None:
            self.check_env(env)
        self.t = 0
        self._states: list[np.ndarray] = []  # the last K observations (E, N, D)
        self._actions: list[np.ndarray] = []  # the actions taken at those steps (E, N, 2)

    def hindsight(self, t: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The demonstration's windows at step t: states (N, K, D), mask (N, K)."""
        td = demonstration_step(t, len(self.demo))
        wins = [hindsight_window(self.demo[:, i], td, self.model.config.context) for i in range(self.model.n_agents)]
        return (torch.from_numpy(np.stack([w[0] for w in wins])), torch.from_numpy(np.stack([w[1] for w in wins])))

    @torch.no_grad()
    def act(self, obs: np.ndarray, world=None) -> np.ndarray:
        """Actions (N, 2) [v_mps, w_radps] for observations (N, D); ``world`` is not read."""
        return self.act_batch(np.asarray(obs)[None])[0]

    @torch.no_grad()
    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Actions (E, N, 2) for observations (E, N, D) of E episodes stepped together (all at step t,
        all conditioned on the one demonstration): one pass of the policy for the E N AUVs.
        E is fixed by the first call after ``reset``."""
        K, n = self.model.config.context, self.model.n_agents
        obs = np.asarray(obs, np.float32)
        E = obs.shape[0]
        self._states = (self._states + [obs])[-K:]
        L = len(self._states)
        z = self.z(self.t).repeat(E, 1)  # (E N, z): rows episode-major, as the reshapes below
        states = torch.from_numpy(np.stack(self._states, axis=2).reshape(E * n, L, -1))
        past = self._actions[-(L - 1):] if L > 1 else []
        actions = np.stack(past + [np.zeros((E, n, 2), np.float32)], axis=2).reshape(E * n, L, 2)
        a = self.model.policy(z, states, torch.from_numpy(actions), self._agents.repeat(E), last_only=True)
        a = a[:, 0].numpy().reshape(E, n, 2)
        self._actions = (self._actions + [a.astype(np.float32)])[-K:]
        self.t += 1
        return a.astype(np.float64)


# --------------------------------------------------------------------------------------------------
# Files: safetensors arrays + JSON config (never pickle).


def save_maigdt(path, model: MAIGDT, demonstration=None, meta: dict | None = None) -> Path:
    """Write the model's weights, scaler and action box (and optionally the demonstration it is meant
    to be conditioned on, as (T+1, N, D)) to ``path`` atomically; ``meta`` adds JSON fields."""
    arrays = module_arrays("model", model)
    if demonstration is not None:
        arrays["demonstration"] = demonstration_observations(demonstration)
    doc = dict(meta or {}, kind=KIND, n_agents=model.n_agents, obs_dim=model.obs_dim,
               config=dataclasses.asdict(model.config), updates=model.updates)
    return save_checkpoint(path, arrays, doc)


def load_maigdt(path) -> tuple[MAIGDT, np.ndarray | None]:
    """The model of a :func:`save_maigdt` file (in eval mode) and its demonstration (or None).

    ValueError, naming the file, for another kind of file, a config this version does not
    know, or arrays whose names or shapes do not fit the stored config."""
    model, arrays = load_sequence_model(path, KIND, "MAIGDT", MAIGDTConfig, MAIGDT,
                                        optional_fields=ADDED_TRAINING_FIELDS)
    n, d = model.n_agents, model.obs_dim
    demo = arrays.get("demonstration")
    if demo is not None and demo.shape[1:] != (n, d):
        raise ValueError(f"{path}: demonstration of shape {demo.shape}, expected (T+1, {n}, {d})")
    return model, demo


def load_maigdt_policy(path, name: str = "maigdt") -> MAIGDTPolicy:
    """The :class:`MAIGDTPolicy` of a policy file (or of a run folder holding ``policy.safetensors``),
    conditioned on the demonstration the file carries (what ``maigdt:RUN`` runs)."""
    from fisher.learn.policy import POLICY_FILE
    path = Path(path)
    if path.is_dir():
        path = path / POLICY_FILE
    model, demo = load_maigdt(path)
    if demo is None:
        raise ValueError(f"{path}: the MAIGDT file carries no demonstration to condition on")
    return MAIGDTPolicy(model, demo, name=name)


# --------------------------------------------------------------------------------------------------
# The offline learner of ``fisher train maigdt`` (fisher.learn.offline's interface).


def load_init(path, option: str = "init") -> MAIGDT:
    """The model of the MAIGDT file ``path`` a run starts from; ValueError, naming ``option`` and
    the file, for a missing or unreadable one."""
    try:
        return load_maigdt(path)[0]
    except FileNotFoundError:
        raise ValueError(f"{option} {str(path)!r}: no such MAIGDT policy file") from None
    except (ValueError, OSError) as e:
        raise ValueError(f"{option} {str(path)!r}: {e}") from None


def initial_model(path, config: MAIGDTConfig, n_agents: int, obs_dim: int, action_low, action_high) -> MAIGDT:
    """The model of MAIGDT file ``path`` to fine-tune (train mode, step counter 0, a fresh AdamW),
    or a ValueError naming the file where its config, N, observation size or action box are not
    the run's."""
    path = Path(path)
    model = load_init(path)
    if model.config != config:
        diff = {f.name: (getattr(model.config, f.name), getattr(config, f.name))
                for f in dataclasses.fields(config) if getattr(model.config, f.name) != getattr(config, f.name)}
        raise ValueError(f"init {str(path)!r}: a model of another config (file, run): {diff}")
    if (model.n_agents, model.obs_dim) != (n_agents, obs_dim):
        raise ValueError(f"init {str(path)!r}: a model for N = {model.n_agents} and observations of size "
                         f"{model.obs_dim}; the run has N = {n_agents} and size {obs_dim}")
    low = np.asarray(action_low, np.float32)
    high = np.asarray(action_high, np.float32)
    if not np.allclose((model.act_centre - model.act_scale).numpy(), low) or \
            not np.allclose((model.act_centre + model.act_scale).numpy(), high):
        raise ValueError(f"init {str(path)!r}: a model of another action box than the run's {low}..{high}")
    model.updates = 0
    return model.train()


@dataclass(frozen=True)
class MAIGDTOfflineConfig:
    """``fisher train maigdt``: the model's config and the file whose first episode conditions the
    evaluation episodes (a ``fisher demos`` dataset of the evaluation scenario); None: the first
    episode of the first training dataset of the evaluation scenario (:func:`conditioning_demonstration`).

    ``init`` (not in the paper; None: a fresh model): a MAIGDT policy file whose weights and
    observation scaler the run starts from, fine-tuning it (a DAgger iteration that goes on from
    the model that drove it); its config must be ``model``.  The optimiser starts afresh.

    ``correction_weight`` (not in the paper; 1: uniform): how many times as often a window whose
    label differs from the applied action (a DAgger correction) is drawn as any other
    (:class:`~fisher.learn.buffers.TrajectoryWindows`)."""

    FILES: ClassVar[tuple[str, ...]] = ("demo", "init")  # fields that locate a file: not settings (offline.file_fields)
    model: MAIGDTConfig = dataclasses.field(default_factory=MAIGDTConfig)
    demo: str | None = None
    init: str | None = None
    correction_weight: float = 1.0

    def __post_init__(self):
        check_correction_weight(self.correction_weight)


def conditioning_demonstration(datasets, scenario: str, demo=None, demo_name: str | None = None):
    """The demonstration (T+1, N, D) that conditions MAIGDT at evaluation, and where it came from.

    SPEC.md: a demonstration of the evaluated scenario by the sim2sim expert, never a trajectory
    of the evaluated episode.  ``demo`` given (a Dataset, e.g. of ``fisher demos``): its first
    episode, and a ValueError unless its scenario is ``scenario`` and its N and D are the training
    data's.  No ``demo``: the first episode of the first of ``datasets`` whose scenario is
    ``scenario``, and a ValueError if there is none.  Returns (observations, source) with source a
    JSON dict (file or dataset index, scenario, expert, seed, steps)."""
    from fisher.data.dataset import check_fits
    if demo is not None:
        what = f"--demo {demo_name}" if demo_name else "demonstration"
        m0 = datasets[0].metadata
        check_fits(demo, int(m0["n_agents"]), int(m0["obs_dim"]), m0["sim"], what)
        if demo.metadata["scenario"] != scenario:
            raise ValueError(f"{what}: a demonstration of scenario {demo.metadata['scenario']!r}; evaluation is "
                             f"on scenario {scenario!r} (SPEC: a demonstration of the same scenario)")
        source, ds = {"source": demo_name or "demo dataset"}, demo
    else:
        hits = [k for k, d in enumerate(datasets) if d.metadata["scenario"] == scenario]
        if not hits:
            raise ValueError(f"no training dataset is of the evaluation scenario {scenario!r} (theirs: "
                             f"{sorted({d.metadata['scenario'] for d in datasets})}); give a demonstration of "
                             "it (--demo FILE, a `fisher demos` dataset)")
        source, ds = {"source": f"training dataset {hits[0]}"}, datasets[hits[0]]
    rec = ds.episodes[0]
    source.update(episode=0, scenario=ds.metadata["scenario"], expert=ds.metadata["expert"], seed=int(rec.seed),
                  steps=int(rec.n_steps))
    return demonstration_observations(rec), source


class MAIGDTLearner(SequenceLearner):
    """MAIGDT as an offline learner of :mod:`fisher.learn.offline` (``fisher train maigdt``).

    Holds the shared :class:`MAIGDT` and, as a buffer (checkpointed with the weights, written into
    the policy file), the demonstration (T+1, N, D) that conditions every evaluation episode.
    Batches: :class:`~fisher.learn.buffers.TrajectoryWindows` of all training files.
    """

    algorithm = "maigdt"
    LOG_FIELDS = ("action_mse", "grad_norm")
    DATA_BUFFERS = ("demonstration",)  # taken from a file: a resumed run checks it against its checkpoint

    def __init__(self, model: MAIGDT, demonstration: np.ndarray, source: dict, config: MAIGDTOfflineConfig,
                 init: dict | None = None):
        super().__init__()
        self.model, self.config, self.source, self.init = model, config, dict(source), init
        self.register_buffer("demonstration", torch.from_numpy(demonstration_observations(demonstration)))

    @classmethod
    def from_datasets(cls, config: MAIGDTOfflineConfig, datasets, n_agents: int, obs_dim: int, action_low,
                      action_high, scenario: str) -> "MAIGDTLearner":
        """A fresh model, its scaler fitted on every state of ``datasets`` (or, with ``config.init``,
        that file's model and scaler), conditioned at evaluation on :func:`conditioning_demonstration`
        (``config.demo`` read from its file)."""
        from fisher.data.dataset import load_dataset
        from fisher.learn.buffers import dataset_scaler
        demo = load_dataset(config.demo) if config.demo is not None else None
        obs, source = conditioning_demonstration(datasets, scenario, demo, config.demo)
        if config.init is None:
            model = MAIGDT(n_agents, obs_dim, action_low, action_high, dataset_scaler(datasets), config.model)
            return cls(model, obs, source, config)
        model = initial_model(config.init, config.model, n_agents, obs_dim, action_low, action_high)
        from fisher.learn.runfiles import file_digest
        return cls(model, obs, source, config, init={"source": str(config.init), "sha256": file_digest(config.init)})

    def make_sampler(self, datasets, seed: int):
        from fisher.learn.buffers import TrajectoryWindows
        return TrajectoryWindows(datasets, context=self.config.model.context, seed=seed,
                                 correction_weight=self.config.correction_weight)

    def summary(self) -> dict:
        """What the learner took from the data: the conditioning demonstration's source (and the
        digest of the file it started from, with ``init``)."""
        return {"demonstration": self.source} | ({"init": dict(self.init)} if self.init else {})

    def evaluation_actor(self):
        """``act(obs (E, N, D)) -> (E, N, 2)`` of one batch of evaluation episodes: a fresh
        :class:`MAIGDTPolicy` on the conditioning demonstration (its context restarts at step 0)."""
        return MAIGDTPolicy(self.model, self.demonstration.numpy()).act_batch

    def save_policy(self, path, meta: dict) -> Path:
        """The model with its demonstration (what ``maigdt:RUN`` loads)."""
        return save_maigdt(path, self.model, self.demonstration.numpy(),
                           dict(meta, algorithm=self.algorithm, demonstration=self.source))
