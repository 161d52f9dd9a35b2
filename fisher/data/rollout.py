"""Run a policy for one episode and record it.

A policy is anything that follows :class:`fisher.protocol.Policy`
(``name``, ``reset(env)``, ``act(obs (N, D), world) -> actions (N, 2)``):
experts read the world state, learned policies the observations; this loop
does not care.  Optionally ``episode_extras() -> dict[str, array]`` adds
per-episode arrays (solver failures, tracking errors) to the record.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from tqdm.auto import tqdm

from fisher.protocol import Policy, episode_extras
from fisher.sim.env import TrackingEnv
from fisher.sim.record import EpisodeRecord, RecordBuilder


def _add_state(builder: RecordBuilder, world) -> None:
    builder.add_state(world.auv_state, world.auv_vel_xy, world.target_pos, world.target_vel, world.time_s)


def rollout(env: TrackingEnv, policy: Policy, seed: int | None = None, progress: bool = False,
            record_observations: bool = False, info_keys: Sequence[str] = ()) -> EpisodeRecord:
    """One episode of ``policy`` in ``env`` from ``reset(seed)``; returns its record.

    The record stores the applied (clipped) actions, the rewards of the env's
    setting and the raw reward terms; ``extras`` hold the action clip count
    per AUV, the current at every state and, with ``record_observations``,
    every AUV's observation at every state ("observations", (T+1, N, D) float32).
    ``info_keys`` names entries of the env's per-agent infos to record at
    every state too, as ``extras["info_" + key]`` (T+1, N, *shape), the reset
    info first: e.g. ``("target_estimate", "target_covariance")`` of an env
    with ``target_source="ekf"``.  A key the reset info lacks raises ValueError.
    """
    obs, infos = env.reset(seed=seed)
    info_keys = tuple(info_keys)
    missing = [k for k in info_keys if k not in infos[env.possible_agents[0]]]
    if missing:
        raise ValueError(f"info_keys: {missing} not in the env's infos; they hold "
                         f"{sorted(infos[env.possible_agents[0]])}")
    recorded = {k: [np.stack([infos[a][k] for a in env.possible_agents])] for k in info_keys}
    observations = [np.stack([obs[a] for a in env.possible_agents])] if record_observations else None
    agents = env.possible_agents
    policy.reset(env)
    world = env.world()
    cfg = env.config
    builder = RecordBuilder(dt_s=cfg.dt_s, scenario=env.scenario.name,
                            seed=env.episode_seed, sim=cfg.sim,
                            reward_setting=cfg.reward.setting, controller=getattr(policy, "name", ""),
                            obstacles=env.layout.obstacles)
    _add_state(builder, world)
    currents = [world.current_xy]
    total = env.max_steps
    bar = tqdm(total=total, desc=f"{getattr(policy, 'name', 'policy')} on {env.scenario.name}",
               disable=not progress, leave=False)
    infos = {}
    while env.agents:
        o = np.stack([obs[a] for a in agents])
        act = np.asarray(policy.act(o, world), dtype=float)
        obs, rew, term, trunc, infos = env.step({a: act[i] for i, a in enumerate(agents)})
        world = env.world()
        builder.add_step(np.stack([infos[a]["applied_action"] for a in agents]), [rew[a] for a in agents],
                         np.stack([infos[a]["reward_terms"] for a in agents]))
        _add_state(builder, world)
        currents.append(world.current_xy)
        if observations is not None:
            observations.append(np.stack([obs[a] for a in agents]))
        for k in info_keys:
            recorded[k].append(np.stack([infos[a][k] for a in agents]))
        bar.update(1)
    bar.close()
    reason = env.termination_reason
    extras = {"action_clip_count": np.array([infos[a]["action_clip_count"] for a in agents]),
              "current_xy": np.array(currents)}
    if observations is not None:
        extras["observations"] = np.stack(observations).astype(np.float32)
    extras.update({f"info_{k}": np.stack(v) for k, v in recorded.items()})
    # A policy may report its own per-episode arrays (e.g. MPC solver failures).
    extras.update(episode_extras(policy))
    return builder.finish(terminated=bool(term[agents[0]]), truncated=bool(trunc[agents[0]]),
                          reason=reason, extras=extras)
