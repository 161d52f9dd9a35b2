"""DAgger relabelling (Ross, Gordon and Bagnell, 2011, "A reduction of imitation learning and
structured prediction to no-regret online learning").

A policy trained on an expert's episodes is only ever shown the expert's states; where its
own errors take it (too close to an obstacle, say) the data are silent.  :class:`Relabelled`
lets the learned policy drive and asks a second controller, the labeller, what it would do
in every state the learner visits; :func:`fisher.data.dataset.record_dataset` with
``labels="expert_action"`` records those answers as the dataset's actions.  Retraining on the
original data plus these episodes is one DAgger iteration (with the learner's mixing weight
beta = 0: the learner's action is always the one applied).
"""
from __future__ import annotations

import numpy as np

from fisher.protocol import episode_extras, observe_applied


def follows_own_plan(policy) -> bool:
    """Whether ``policy`` (or a policy it wraps, as ``.policy``) acts from a plan of its own rather than
    from the state it is given (``follows_own_plan = True``: the sim2sim experts)."""
    while policy is not None:
        if getattr(policy, "follows_own_plan", False):
            return True
        policy = getattr(policy, "policy", None)
    return False


class Relabelled:
    """``driver`` acts; ``labeller``'s action at each visited state is kept as the label.

    Both see the same observations and world state at every step; the labeller's action
    is never applied, so its own internal state (a tracker's plan, a filter's memory)
    follows the driver's episode.  The labels are clipped to the env's action box, as the
    env clips an applied action.

    ``conditioning`` (T_c + 1, N, D), optional: the demonstration's states a conditioned
    driver (a MAIGDT) reads, stored with every episode as ``extras["hindsight_observations"]``
    so that training on the labels sees the same conditioning input the driver had
    (:class:`fisher.learn.buffers.TrajectoryWindows`).

    A labeller that reports which of its conditions changed each AUV's action (``last_barriers``
    (N,) after each ``act``: the CBF filter, :class:`fisher.experts.safety.SafetyFilter`) has those
    reports stored as ``extras["label_barriers"]`` (T, N) int8.
    """

    def __init__(self, driver, labeller, conditioning=None):
        for role, pol in (("driver", driver), ("labeller", labeller)):
            if not (callable(getattr(pol, "act", None)) and callable(getattr(pol, "reset", None))):
                raise TypeError(f"{role} must be a policy (reset(env), act(obs, world)), got {type(pol).__name__}")
        if follows_own_plan(labeller):
            raise ValueError(f"labeller {getattr(labeller, 'name', type(labeller).__name__)} flies a plan of its own "
                             "(sim2sim: a sim1 episode beside the sim2 one), not from the state it is shown: its "
                             "labels would steer back to that plan. Label with a controller that acts on the state, "
                             "e.g. mpc, cbf:POLICY or a learned policy")
        if conditioning is not None:
            conditioning = np.asarray(conditioning, np.float32)
            if conditioning.ndim != 3 or len(conditioning) < 2 or not np.all(np.isfinite(conditioning)):
                raise ValueError(f"conditioning must be finite states (T_c + 1 >= 2, N, D), got {conditioning.shape}")
        self.driver, self.labeller, self.conditioning = driver, labeller, conditioning
        self.name = f"{getattr(driver, 'name', 'driver')}-labelled-by-{getattr(labeller, 'name', 'labeller')}"
        self._labels: list[np.ndarray] = []
        self._barriers: list[np.ndarray] = []

    def reset(self, env) -> None:
        self.driver.reset(env)
        self.labeller.reset(env)
        space = env.action_space(env.possible_agents[0])
        self._low, self._high = np.asarray(space.low, float), np.asarray(space.high, float)
        self._labels, self._barriers = [], []

    def act(self, obs: np.ndarray, world) -> np.ndarray:
        """(N, 2) the driver's action; the labeller's (N, 2), clipped to the box, is stored."""
        label = np.asarray(self.labeller.act(obs, world), float)
        action = np.asarray(self.driver.act(obs, world), float)
        if label.shape != action.shape:
            raise ValueError(f"labeller's action has shape {label.shape}, the driver's {action.shape}")
        self._labels.append(np.clip(label, self._low, self._high))
        barriers = getattr(self.labeller, "last_barriers", None)
        if barriers is not None:
            self._barriers.append(np.asarray(barriers, np.int8))
        # what the AUVs get is the driver's action (clipped by the env): a labeller that remembers its
        # last input (the MPC's input-rate term) remembers that one, not its unapplied label
        observe_applied(self.labeller, np.clip(action, self._low, self._high))
        return action

    def episode_extras(self) -> dict[str, np.ndarray]:
        """The driver's extras, ``expert_action`` (T, N, 2), the labeller's action at each step, and
        ``hindsight_observations`` where the driver's conditioning was given, ``label_barriers``
        (T, N) where the labeller reports them."""
        extras = episode_extras(self.driver)
        extras["expert_action"] = np.stack(self._labels) if self._labels else np.zeros((0, 0, 2))
        if self.conditioning is not None:
            extras["hindsight_observations"] = self.conditioning
        if self._barriers and len(self._barriers) == len(self._labels):
            extras["label_barriers"] = np.stack(self._barriers)
        return extras
