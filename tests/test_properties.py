"""Property-based tests of the scenario loader: any JSON-like input either gives
a Scenario or a ValueError with a message, never another exception."""
import json
import math
import os
import tempfile
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fisher.sim.scenarios import (
    _ALLOWED_KEYS,
    Scenario,
    load_scenario_json,
    sample_layout,
    scenario_from_dict,
    scenario_to_dict,
    get_scenario,
)

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])

numbers = st.one_of(
    st.integers(min_value=-10, max_value=300),
    st.integers(min_value=-(10 ** 400), max_value=10 ** 400),
    st.sampled_from([400, 5000]).map(lambda e: -(10 ** e)),  # beyond the float range; beyond str()
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-200, max_value=200),
)
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8))
json_like = st.recursive(
    scalars,
    lambda children: st.one_of(st.lists(children, max_size=5),
                               st.dictionaries(st.one_of(st.text(max_size=6), st.integers()), children, max_size=4)),
    max_leaves=20,
)
points = st.lists(st.lists(numbers, min_size=2, max_size=2), min_size=0, max_size=6)
obstacle = st.fixed_dictionaries({"center": st.one_of(st.lists(numbers, min_size=2, max_size=2), json_like),
                                  "radius_m": st.one_of(numbers, json_like)})
# plausible values per field, so that the deeper checks (geometry, limits) are reached too
field_values = {
    "name": st.one_of(st.text(max_size=5), json_like),
    "target_path": st.one_of(points, json_like),
    "target_speed_mps": st.one_of(numbers, json_like),
    "obstacles": st.one_of(st.lists(obstacle, max_size=3), json_like),
    "auv_starts": st.one_of(points, json_like),
    "start_heading_rad": numbers,
    "duration_s": numbers,
    "description": st.one_of(st.text(max_size=5), json_like),
    "generator": st.one_of(st.sampled_from(["G1", "G2", "G3"]), json_like),
}
scenario_like = st.fixed_dictionaries(
    {}, optional={**field_values, "extra": json_like})


def _check(call, allowed=(ValueError,)):
    """call() returns, or raises ValueError (or ``allowed``) with a one-line message."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a randomised path near an obstacle may warn: allowed
            return call()
    except allowed as e:
        assert str(e).strip(), "a ValueError needs a message"
        assert "\n" not in str(e)
        return None


@SETTINGS
@given(json_like)
def test_any_json_value(value):
    _check(lambda: scenario_from_dict(value, "random.json"))


@SETTINGS
@given(scenario_like)
def test_scenario_shaped_dicts(d):
    s = _check(lambda: scenario_from_dict(d, "random.json"))
    if s is not None:
        assert isinstance(s, Scenario)
        assert np.isfinite(s.target_path_xy).all() and np.isfinite(s.obstacles).all()
        # a loaded scenario gives a layout or a ValueError (e.g. a default start inside an obstacle)
        for randomize in (False, True):
            _check(lambda: sample_layout(s, 2, np.random.default_rng(0), randomize=randomize))
        # and round-trips through its dict
        assert scenario_to_dict(scenario_from_dict(scenario_to_dict(s))) == scenario_to_dict(s)


@SETTINGS
@given(st.sampled_from(list(_ALLOWED_KEYS)), json_like)
def test_one_field_of_a_good_scenario_replaced(key, value):
    d = scenario_to_dict(get_scenario("3"))
    d[key] = value
    _check(lambda: scenario_from_dict(d, "mutated.json"))


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=300))
def test_any_file_content(data):
    fd, name = tempfile.mkstemp(suffix=".json")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        _check(lambda: load_scenario_json(name))
    finally:
        os.unlink(name)


@settings(max_examples=100, deadline=None)
@given(scenario_like)
def test_json_text_of_random_dicts(d):
    try:
        text = json.dumps(d)
    except ValueError:  # an int too long for str(): json.dumps refuses it
        return
    fd, name = tempfile.mkstemp(suffix=".json")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        _check(lambda: load_scenario_json(name))
    finally:
        os.unlink(name)


def test_nan_and_huge_numbers_in_every_numeric_field():
    base = scenario_to_dict(get_scenario("3"))
    for key in ("target_speed_mps", "start_heading_rad", "duration_s"):
        for bad in (math.nan, math.inf, 10 ** 400, -(10 ** 5000)):
            assert _check(lambda: scenario_from_dict({**base, key: bad})) is None


@SETTINGS
@given(st.fixed_dictionaries({}, optional={
    "path_jitter_m": scalars, "deviation_prob": scalars, "deviation_amplitude_m": scalars,
    "obstacle_jitter_m": scalars, "obstacle_radius_range_m": st.one_of(st.tuples(numbers, numbers), json_like),
    "target_speed_range_mps": st.one_of(st.tuples(numbers, numbers), json_like)}))
def test_randomization_config(kw):
    from fisher.sim.scenarios import RandomizationConfig

    cfg = _check(lambda: RandomizationConfig(**kw))
    if cfg is not None:  # an accepted randomisation gives layouts (or a ValueError naming the problem)
        _check(lambda: sample_layout(get_scenario("3"), 3, np.random.default_rng(1), randomize=True,
                                     randomization=cfg))


@SETTINGS
@given(st.one_of(json_like, st.integers(min_value=-(10 ** 400), max_value=10 ** 400)))
def test_get_scenario_and_n_agents(value):
    # a string with "/" or ending in ".json" is a path: missing files are FileNotFoundError
    _check(lambda: get_scenario(value) if not isinstance(value, (dict, list)) else None,
           (ValueError, FileNotFoundError))
    _check(lambda: get_scenario(f"{value}/x.json"), (ValueError, FileNotFoundError))
    _check(lambda: get_scenario("3").start_positions(value))
