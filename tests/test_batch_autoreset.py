"""BatchEnv same-step autoreset, checked against the same episodes stepped one at a time."""
import dataclasses

import numpy as np
import pytest

from fisher.sim.batch import BatchEnv
from fisher.sim.config import config_with_overrides
from fisher.sim.names import STATUS_NAMES
from fisher.sim.scenarios import get_scenario

B = 3


def _short_scenario():
    # A 16 s time limit, so some episodes truncate while others end by losing the target.
    return dataclasses.replace(get_scenario("1"), name="short", duration_s=16.0)


def _action(seed: int, k: int, n: int) -> np.ndarray:
    """A deterministic action of episode ``seed`` at its step ``k``: slow AUVs lose the
    target (terminated), fast ones keep up until the time limit (truncated)."""
    v = [0.0, 0.4, 1.3][seed % 3] + 0.05 * np.sin(0.1 * k + np.arange(n))
    return np.stack([np.clip(v, 0.0, None), 0.2 * np.cos(0.05 * k + seed) * np.ones(n)], axis=1)


def _single_episode(scenario, config, n, seed):
    """One episode alone in a batch of one: observations, rewards and how it ended."""
    env = BatchEnv(scenario, n, 1, config)
    obs, _ = env.reset(seed=seed)
    observations, rewards, applied = [obs[0]], [], []
    k = 0
    while True:
        obs, rew, term, trunc, info = env.step(_action(seed, k, n)[None])
        observations.append(obs[0])
        rewards.append(rew[0])
        applied.append(info["applied_action"][0])
        k += 1
        if term[0] or trunc[0]:
            return dict(obs=np.array(observations), rew=np.array(rewards), applied=np.array(applied),
                        terminated=bool(term[0]), reason=STATUS_NAMES[int(info["status"][0])])


@pytest.mark.parametrize("sim", ["sim1", "sim2"])
def test_autoreset_rows_equal_episodes_run_alone(sim):
    n = 2
    scenario = _short_scenario()
    config = config_with_overrides(sim, {"action_mode": "unicycle"})
    env = BatchEnv(scenario, n, B, config, autoreset=True)
    obs, _ = env.reset(seed=10)
    # Per row: the episodes it has run, each as the list of its observations.
    current = [dict(seed=10 + b, obs=[obs[b]], rew=[], applied=[], k=0) for b in range(B)]
    finished = {b: [] for b in range(B)}
    for _ in range(600):
        act = np.stack([_action(c["seed"], c["k"], n) for c in current])
        obs, rew, term, trunc, info = env.step(act)
        assert np.isfinite(obs).all()
        for b in range(B):
            c = current[b]
            # final_obs is where this row's transition led, whether or not it was reset.
            c["obs"].append(info["final_obs"][b])
            c["rew"].append(rew[b])
            c["applied"].append(info["applied_action"][b])
            c["k"] += 1
            ended = bool(term[b] or trunc[b])
            assert info["reset"][b] == ended
            if ended:
                finished[b].append(dict(c, terminated=bool(term[b]), reason=STATUS_NAMES[int(info["status"][b])]))
                current[b] = dict(seed=c["seed"] + B, obs=[obs[b]], rew=[], applied=[], k=0)
            else:
                np.testing.assert_array_equal(info["final_obs"][b], obs[b])
    reasons = {e["reason"] for eps in finished.values() for e in eps}
    assert {"target_lost", "time_limit"} <= reasons, reasons  # both kinds of end were exercised
    checked = 0
    for b in range(B):
        assert len(finished[b]) >= 2  # at least one reset and a second full episode per row
        for ep in finished[b]:
            alone = _single_episode(scenario, config, n, ep["seed"])
            assert alone["reason"] == ep["reason"] and alone["terminated"] == ep["terminated"]
            np.testing.assert_array_equal(np.array(ep["obs"]), alone["obs"])
            np.testing.assert_array_equal(np.array(ep["rew"]), alone["rew"])
            np.testing.assert_array_equal(np.array(ep["applied"]), alone["applied"])
            checked += 1
        # The episode in progress started from the reset observation of its seed, as alone.
        first = BatchEnv(scenario, n, 1, config).reset(seed=current[b]["seed"])[0][0]
        np.testing.assert_array_equal(current[b]["obs"][0], first)
    assert checked >= 2 * B


def test_without_autoreset_finished_rows_freeze():
    scenario = _short_scenario()
    config = config_with_overrides("sim1", {"action_mode": "unicycle"})
    env = BatchEnv(scenario, 2, 2, config)
    env.reset(seed=0)
    act = np.zeros((2, 2, 2))
    act[1, :, 0] = 1.3  # row 1 keeps up, row 0 stands still and loses the target
    for _ in range(400):
        obs, rew, term, trunc, info = env.step(act)
        if term[0]:
            break
    assert term[0] and not info["reset"][0]
    frozen = obs[0].copy()
    obs, rew, term, trunc, info = env.step(act)
    assert term[0] and not info["stepped"][0] and not info["reset"][0]
    np.testing.assert_array_equal(obs[0], frozen)
    assert np.all(rew[0] == 0.0) and info["stepped"][1]


def test_applied_action_is_the_clipped_action():
    config = config_with_overrides("sim2", {})
    env = BatchEnv("1", 2, 1, config)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([[[5.0, 3.0], [1.0, -0.5]]]))
    np.testing.assert_allclose(info["applied_action"][0], [[config.v_max_mps, config.w_max_radps], [1.0, -0.5]])
    assert info["action_clip_count"][0].tolist() == [1, 0]
