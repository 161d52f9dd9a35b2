"""Property tests: any action dict given to env.step either steps or raises ValueError with a message."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fisher import make_env

AGENTS = ["auv_0", "auv_1"]

_scalar = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-10 ** 400, max_value=10 ** 400),
                    st.text(max_size=3), st.none(), st.booleans())
_action = st.one_of(
    st.lists(st.floats(-5, 5), min_size=2, max_size=2).map(np.array),  # well formed
    st.lists(_scalar, max_size=4),
    _scalar,
    st.dictionaries(st.text(max_size=2), _scalar, max_size=2),
)
_keys = st.one_of(st.sampled_from(AGENTS), st.text(max_size=6), st.integers(-3, 3))


@pytest.fixture(scope="module")
def env():
    return make_env("1", 2, sim="sim2", seed=0)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(actions=st.one_of(
    st.fixed_dictionaries({a: _action for a in AGENTS}),
    st.dictionaries(_keys, _action, max_size=4),
    st.lists(_action, max_size=3),
))
def test_step_works_or_raises_value_error(env, actions):
    env.reset(seed=1)
    obs_before = env.world().auv_state.copy()
    try:
        obs, rewards, term, trunc, infos = env.step(actions)
    except ValueError as e:
        assert str(e)  # a message, naming what was wrong
        np.testing.assert_array_equal(env.world().auv_state, obs_before)  # a refused step changes nothing
        return
    assert isinstance(actions, dict) and set(actions) == set(AGENTS)
    for a in AGENTS:
        assert np.isfinite(obs[a]).all() and np.isfinite(rewards[a])
        applied = infos[a]["applied_action"]
        assert 0.0 <= applied[0] <= env.config.v_max_mps and abs(applied[1]) <= env.config.w_max_radps


def test_an_unknown_agent_is_refused(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="auv_7"):
        env.step({"auv_0": [1.0, 0.0], "auv_1": [1.0, 0.0], "auv_7": [1.0, 0.0]})


@pytest.mark.parametrize("seed", [1.5, -1, 2 ** 63, True, "3", [1, 2]])
def test_bad_seeds_are_refused(env, seed):
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)
