"""Episode returns and the normalised reward of Section V-C (Figs. 6-7).

Return of an episode: the environment's *cooperative* reward, averaged over
the N agents and summed over the steps.  The rewards are penalties, so an
episode that terminates early (collision, lost target) would score well just
for being short; its return therefore runs over the full horizon: every step
left to the scenario's time limit is credited with the reward of a failed
team, :func:`failure_reward`: the target at the sonar detection radius (the
edge of being lost) and no connectivity (lambda = 0).  That is worse than
any step of a team that still tracks, so a policy that collides at once
scores below one that drifts off slowly (the last step's own reward would
not do: two AUVs touching have a high lambda, which the reward pays for).

Normalised reward: (R - R_random) / (R_expert - R_random), R_random the mean
return of uniformly random actions and R_expert that of the demonstrations'
expert, both measured on the same evaluation seeds (the same layouts).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from fisher.data.rollout import rollout
from fisher.sim.batch import BatchEnv
from fisher.sim.env import TrackingEnv
from fisher.sim.record import EpisodeRecord
from fisher.sim.reward import SETTINGS, RewardConfig, combine, consistency_term, reward_from_terms, tracking_term
from fisher.sim.sonar import SonarParams, detection_radius


def failure_reward(n_agents: int, reward: RewardConfig = RewardConfig(), sonar: SonarParams = SonarParams()) -> float:
    """Per-step cooperative reward of a failed team: every AUV at the detection radius
    from the target (r_tc = r_c - d_min), no AUV near another or an obstacle, lambda = 0."""
    r_track = tracking_term(detection_radius(sonar), reward.d_min_m)
    r_l = consistency_term(0.0, reward.lambda0_per_agent * n_agents, reward.lambda_max_per_agent * n_agents)
    a, b = SETTINGS["cooperative"]
    return float(combine(r_track, r_track, 0.0, r_l, a, b, reward.w1, reward.w2, reward.w3_times_n / n_agents))


def horizon_return(team_rewards, max_steps: int, terminated: bool, n_agents: int) -> float:
    """Sum of the per-step team rewards (T,), extended to ``max_steps`` with
    :func:`failure_reward` if the episode terminated early."""
    r = np.asarray(team_rewards, dtype=float)
    if len(r) == 0:
        raise ValueError("an episode needs at least one step")
    left = max(int(max_steps) - len(r), 0) if terminated else 0
    return float(r.sum() + left * failure_reward(n_agents))


def record_return(record: EpisodeRecord, max_steps: int) -> float:
    """The horizon return of a recorded episode (any policy: experts run through ``rollout``)."""
    team = reward_from_terms(record.reward_terms, "cooperative", record.n_agents).mean(axis=1)
    return horizon_return(team, max_steps, record.terminated, record.n_agents)


def batch_returns(act, scenario, n_agents: int, config, seeds) -> np.ndarray:
    """Returns (E,) of the team policy ``act(obs (E, N, D)) -> actions (E, N, 2)``, one
    episode per seed, all E stepped together in one :class:`BatchEnv`.

    An ``act`` with a method ``observe(reward_terms (E, N, 4), reward_config)`` is told the raw
    reward terms of every step just taken (with the env's :class:`RewardConfig`), before it acts
    again: a return-conditioned policy (DT) tracks its return-to-go from them, since the
    observations alone do not give the reward.

    Torch's global RNG is left as it was: a learned policy may draw from it even when it acts
    deterministically (a squashed Gaussian's noise, dropout), and a training run's weights must
    not depend on when or how long it was evaluated."""
    with torch.random.fork_rng(devices=[]):
        return _batch_returns(act, scenario, n_agents, config, seeds)


def _batch_returns(act, scenario, n_agents: int, config, seeds) -> np.ndarray:
    seeds = [int(s) for s in seeds]
    env = BatchEnv(scenario, n_agents, len(seeds), config)
    obs, _ = env.reset(seed=seeds)
    sums, lengths = np.zeros(len(seeds)), np.zeros(len(seeds), dtype=int)
    terminated = np.zeros(len(seeds), dtype=bool)
    done = np.zeros(len(seeds), dtype=bool)
    observe = getattr(act, "observe", None)
    while not done.all():
        obs, _, term, trunc, info = env.step(act(obs))
        if observe is not None:
            observe(info["reward_terms"], config.reward)
        team = reward_from_terms(info["reward_terms"], "cooperative", n_agents).mean(axis=1)
        stepped = info["stepped"]
        sums[stepped] += team[stepped]
        lengths += stepped
        terminated |= term & stepped
        done = term | trunc
    left = np.where(terminated, np.maximum(env.max_steps - lengths, 0), 0)
    return sums + left * failure_reward(n_agents)


def random_returns(scenario, n_agents: int, config, seeds, rng_seed: int = 0, repeats: int = 8) -> np.ndarray:
    """Returns (E * repeats,) of uniformly random actions in the action box, ``repeats``
    random episodes per layout (one random episode per layout varies by thousands)."""
    lim = config.limits
    rng = np.random.default_rng(rng_seed)

    def act(obs):
        shape = obs.shape[:2]
        return np.stack([rng.uniform(0.0, lim.v_max_mps, shape), rng.uniform(-lim.w_max_radps, lim.w_max_radps,
                                                                                shape)], axis=-1)
    return batch_returns(act, scenario, n_agents, config, [s for s in seeds for _ in range(repeats)])


def episode_outcomes(policy, scenario, n_agents: int, config, seeds, progress: bool = False,
                     label: str = "", describe=None) -> list[dict]:
    """How each episode of any policy ends: one :func:`~fisher.data.rollout.rollout` per seed
    in a TrackingEnv of ``config``; per episode a dict of ``seed``, ``steps``, ``max_steps``,
    ``reason`` (the termination reason) and ``return`` (the horizon return).  ``describe``:
    a function of the episode's record whose dict joins its entry (the command line passes
    :func:`fisher.eval.metrics.metrics`, which this layer may not import)."""
    from tqdm.auto import tqdm

    env = TrackingEnv(scenario, n_agents, config)
    out = []
    for s in tqdm([int(s) for s in seeds], disable=not progress, desc=label or None, unit="episode"):
        rec = rollout(env, policy, seed=s)
        out.append({"seed": s, "steps": rec.n_steps, "max_steps": env.max_steps, "reason": rec.termination_reason,
                    "return": record_return(rec, env.max_steps), **(describe(rec) if describe else {})})
    return out


def policy_returns(policy, scenario, n_agents: int, config, seeds) -> np.ndarray:
    """Returns (E,) of any policy (an expert through its own ``reset``/``act``), one
    :func:`~fisher.data.rollout.rollout` per seed in a TrackingEnv of ``config``."""
    return np.array([o["return"] for o in episode_outcomes(policy, scenario, n_agents, config, seeds)])


def measure_reference(expert_policy, scenario, n_agents: int, config, seeds) -> "NormalisedReward":
    """R_random (:func:`random_returns`) and R_expert (:func:`policy_returns` of ``expert_policy``)
    on the evaluation seeds ``seeds`` of ``config`` (sim2)."""
    rand = random_returns(scenario, n_agents, config, seeds)
    exp = policy_returns(expert_policy, scenario, n_agents, config, seeds)
    return NormalisedReward(float(rand.mean()), float(exp.mean()), tuple(seeds))


@dataclass(frozen=True)
class NormalisedReward:
    """(R - random) / (expert - random); ``random`` and ``expert`` are mean returns, measured on
    the evaluation seeds ``seeds`` (None: not recorded, e.g. a hand-made reference in a test)."""

    random: float
    expert: float
    seeds: tuple[int, ...] | None = None

    def __post_init__(self):
        if not (np.isfinite(self.random) and np.isfinite(self.expert)) or self.expert <= self.random:
            raise ValueError(f"normalised reward needs finite returns with expert > random; got expert "
                             f"{self.expert}, random {self.random}")
        if self.seeds is not None:
            object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))  # JSON gives a list back

    def check_seeds(self, seeds) -> None:
        """ValueError if the reference was measured on other evaluation seeds than ``seeds``: a
        curve normalised against other layouts' returns would be silently off."""
        if self.seeds is not None and self.seeds != tuple(int(s) for s in seeds):
            raise ValueError(f"the reference returns were measured on seeds {_span(self.seeds)}, the run "
                             f"evaluates on {_span(seeds)}")

    def __call__(self, returns) -> float:
        return float((np.mean(returns) - self.random) / (self.expert - self.random))


def _span(seeds) -> str:
    seeds = [int(s) for s in seeds]
    return f"{seeds[0]}..{seeds[-1]} ({len(seeds)})" if seeds else "none"
