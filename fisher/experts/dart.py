"""DART demonstrations (Laskey et al., 2017, "DART: noise injection for robust imitation learning").

A policy that imitates clean demonstrations drifts off them and has never seen how the
expert gets back.  :class:`NoisyExpert` makes the expert act with Gaussian noise added to
each action it commands, so its episodes wander round the clean ones, and reports the
expert's own, clean action at every visited state as ``episode_extras()["expert_action"]``;
:func:`fisher.data.dataset.record_dataset` with ``labels="expert_action"`` records those as
the dataset's actions.  With the sim2sim APF expert the clean action after a push is the
tracker's way back to the APF plan: a recovery label.
"""
from __future__ import annotations

import numpy as np

from fisher.protocol import episode_extras


class NoisyExpert:
    """``expert`` acting with noise; the clean actions it would have taken are kept as labels.

    sigma: standard deviation of the added noise as a fraction of each action's half range
    (v_des: half of [0, v_max] m/s; w_des: w_max rad/s), in [0, 1]; the noisy action is
    clipped to the env's box.  The noise of an episode is drawn from a generator seeded by
    the episode's seed, so a recording is repeatable.
    """

    def __init__(self, expert, sigma: float):
        if not isinstance(sigma, (int, float)) or isinstance(sigma, bool) or not 0.0 <= float(sigma) <= 1.0:
            raise ValueError(f"sigma must be a number in [0, 1] (a fraction of the action's half range), got {sigma!r}")
        self.expert, self.sigma = expert, float(sigma)
        self.name = f"{getattr(expert, 'name', 'expert')}-dart{self.sigma:g}"
        self._labels: list[np.ndarray] = []

    def reset(self, env) -> None:
        self.expert.reset(env)
        space = env.action_space(env.possible_agents[0])
        self._low, self._high = np.asarray(space.low, float), np.asarray(space.high, float)
        self._rng = np.random.default_rng([max(int(env.episode_seed), 0), 0xDA27])  # -1: unseeded
        self._labels = []

    def act(self, obs: np.ndarray, world) -> np.ndarray:
        """(N, 2) the commanded action: the expert's (N, 2), clipped to the box, plus noise, clipped."""
        clean = np.clip(np.asarray(self.expert.act(obs, world), float), self._low, self._high)
        self._labels.append(clean)
        noise = self.sigma * (self._high - self._low) / 2.0 * self._rng.standard_normal(clean.shape)
        return np.clip(clean + noise, self._low, self._high)

    def episode_extras(self) -> dict[str, np.ndarray]:
        """The expert's own extras and ``expert_action`` (T, N, 2), its clean action at each step."""
        extras = episode_extras(self.expert)
        extras["expert_action"] = np.stack(self._labels) if self._labels else np.zeros((0, 0, 2))
        return extras
