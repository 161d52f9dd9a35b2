"""A real client wraps the env: TorchRL's PettingZooWrapper (what BenchMARL uses) on sim2."""
import numpy as np
import pytest

from fisher import make_env

torchrl_pz = pytest.importorskip("torchrl.envs.libs.pettingzoo")


def test_torchrl_rollout_of_sim2_matches_the_env():
    env = make_env("1", 2, sim="sim2", seed=3)
    wrapped = torchrl_pz.PettingZooWrapper(env, use_mask=True, categorical_actions=False, return_state=False)
    assert set(wrapped.group_map) == {"auv"}
    td = wrapped.rollout(40)  # random actions from the action spec
    assert td.batch_size[0] == 40
    obs = td["auv", "observation"].numpy()
    actions = td["auv", "action"].numpy().astype(np.float64)
    rewards = td["next", "auv", "reward"].numpy()[..., 0]
    assert obs.shape == (40, 2, 12) and np.isfinite(obs).all()
    assert td["next", "auv", "info", "reward_terms"].shape[-1] == 4
    # Replaying the same actions in a fresh env gives the same observations and rewards.
    ref = make_env("1", 2, sim="sim2", seed=3)
    o, _ = ref.reset(seed=env.episode_seed)  # the wrapper resets the same env object
    for k in range(40):
        np.testing.assert_allclose(obs[k], np.stack([o[a] for a in ref.possible_agents]), atol=1e-6)
        o, r, _, _, info = ref.step({a: actions[k, i] for i, a in enumerate(ref.possible_agents)})
        np.testing.assert_allclose(rewards[k], [r[a] for a in ref.possible_agents], rtol=1e-5, atol=1e-5)
