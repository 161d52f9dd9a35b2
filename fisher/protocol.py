"""The one policy protocol: every controller, expert or learned, is driven the same way.

``rollout``, ``metrics`` and ``compare`` see only this.  A module of any layer
may import it (it imports nothing of ``fisher``).
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """A controller of N AUVs.

    ``name``: a short label for tables and plots.  ``reset(env)``: called once
    after each ``env.reset``; reads what it needs of the env (its config and
    action limits, ``env.world()``, the layout).  ``act(obs, world)``: the
    actions (N, 2) for the observations (N, D) float32 and the true world
    state (a :class:`fisher.sim.batch.WorldState`; experts read it, learned
    policies the observations).
    """

    name: str

    def reset(self, env: Any) -> None: ...

    def act(self, obs: np.ndarray, world: Any) -> np.ndarray: ...


def observe_applied(policy: Policy, action: np.ndarray) -> None:
    """Tell ``policy`` the actions (N, 2) the AUVs were given this step, where they were not its own
    (a filter changed them, or another policy drove while it only labelled), by its
    ``observe_applied(action)`` method if it has one.  A controller that penalises the change of
    its input (the MPC expert) takes the change from these."""
    hook = getattr(policy, "observe_applied", None)
    if hook is not None:
        hook(np.asarray(action, float))


def episode_extras(policy: Policy) -> dict[str, np.ndarray]:
    """The optional per-episode arrays a policy reports (solver failures, tracking
    errors), from its ``episode_extras()`` method if it has one."""
    extras = getattr(policy, "episode_extras", None)
    return {k: np.asarray(v) for k, v in extras().items()} if extras is not None else {}
