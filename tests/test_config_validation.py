"""EnvConfig refuses every bad value up front, with one line naming the field,
the value and what is allowed; the time step is checked against the computed
stability bound of the vehicle's integrator."""
import dataclasses
import math
import re

import numpy as np
import pytest

from fisher.dynamics import stability
from fisher.dynamics.params import LowLevelParams, VehicleParams
from fisher.dynamics.stability import max_stable_dt
from fisher.sim.config import EnvConfig, config_with_overrides
from fisher.sim.reward import RewardConfig
from fisher.sim.sonar import SonarParams

INF, NAN = float("inf"), float("nan")


def _one_line_error(match: str, **kw) -> str:
    with pytest.raises(ValueError) as e:
        EnvConfig(**kw)
    msg = str(e.value)
    assert "\n" not in msg and re.search(match, msg), msg
    return msg


@pytest.mark.parametrize("name, value", [
    ("dt_s", INF), ("dt_s", NAN), ("dt_s", 0.0), ("dt_s", -0.08), ("dt_s", "0.08"), ("dt_s", True), ("dt_s", 10 ** 400),
    ("v_max_mps", INF), ("v_max_mps", 0.0), ("w_max_radps", NAN), ("w_max_radps", -1.0),
    ("lost_time_s", INF), ("lost_time_s", NAN), ("lost_time_s", 0.0), ("lost_time_s", 10 ** 400),
    ("sigma_range_m", INF), ("sigma_range_m", -0.1), ("sigma_bearing_rad", NAN), ("sigma_velocity_mps", INF),
    ("auv_collision_distance_m", INF), ("auv_collision_distance_m", -1.0),
])
def test_real_fields_must_be_finite_and_in_range(name, value):
    msg = _one_line_error(name, **{name: value})
    assert "finite number" in msg  # what is allowed
    shown = "digits" if isinstance(value, int) and not isinstance(value, bool) else repr(value)
    assert shown in msg  # the value


def test_issue_cases():
    # dt_s = inf and sigma_range_m = inf were accepted; lost_time_s = inf raised OverflowError later
    _one_line_error(r"dt_s must be a finite number > 0, got inf", dt_s=INF)
    _one_line_error(r"sigma_range_m must be a finite number >= 0, got inf", sigma_range_m=INF)
    _one_line_error(r"lost_time_s must be a finite number > 0, got inf", lost_time_s=INF)
    with pytest.raises(ValueError, match="lost_time_s"):
        config_with_overrides("sim2", {"lost_time_s": INF})


@pytest.mark.parametrize("name, value", [
    ("n_obstacles_observed", -1), ("n_obstacles_observed", 17), ("n_obstacles_observed", 2.0),
    ("n_obstacles_observed", True), ("n_path_points", 8), ("n_path_points", 10 ** 400), ("n_path_points", "1024"),
])
def test_integer_fields(name, value):
    msg = _one_line_error(name, **{name: value})
    assert "integer in [" in msg


@pytest.mark.parametrize("name, value", [("sim", "sim3"), ("integrator", "rk45"), ("action_mode", 3),
                                         ("target_source", None), ("randomize", 1), ("randomize", "yes")])
def test_choices_and_flags(name, value):
    _one_line_error(name, **{name: value})


def test_lost_time_shorter_than_a_step():
    _one_line_error(r"lost_time_s = 0.01 s is shorter than one step.*dt_s = 0.08", lost_time_s=0.01)


@pytest.mark.parametrize("name, value, match", [
    ("vehicle", VehicleParams(mass_kg=INF), r"vehicle\.mass_kg must be finite"),
    ("lowlevel", LowLevelParams(x_max_n=INF), r"lowlevel\.x_max_n must be finite"),
    ("reward", RewardConfig(w1=NAN), r"reward\.w1 must be finite"),
    ("sonar", SonarParams(noise_level_db=INF), r"sonar\.noise_level_db must be finite"),
    ("randomization", None, r"randomization must be a RandomizationConfig"),
    ("reward", "cooperative", r"reward must be a RewardConfig"),
])
def test_nested_configs(name, value, match):
    # these nested objects construct (their own checks do not look at finiteness) but EnvConfig refuses them
    _one_line_error(match, **{name: value})


def test_defaults_and_table1_pass():
    EnvConfig()
    EnvConfig(integrator="euler")
    config_with_overrides("sim1", {})
    config_with_overrides("sim2", {"reward_setting": "mixed"})


# --------------------------------------------------------------------------- the time step


def test_dt_beyond_the_stability_bound_is_refused_with_the_bound():
    msg = _one_line_error(r"dt_s = 1.0 s is too long for the rk4 step", dt_s=1.0)
    bound = float(re.search(r"dt_s <= ([0-9.]+) s", msg).group(1))
    assert bound == pytest.approx(max_stable_dt(method="rk4"), abs=1e-4)
    msg = _one_line_error(r"too long for the euler step", dt_s=1.0, integrator="euler")
    assert float(re.search(r"dt_s <= ([0-9.]+) s", msg).group(1)) == pytest.approx(
        max_stable_dt(method="euler"), abs=1e-4)
    # sim1 moves particles exactly: no integrator, no bound
    config_with_overrides("sim1", {"dt_s": 1.0})


def test_bound_values_and_edges():
    rk4, euler = max_stable_dt(method="rk4"), max_stable_dt(method="euler")
    assert rk4 == pytest.approx(0.2671, abs=5e-4)
    assert euler == pytest.approx(0.3082, abs=5e-4)
    for method, b in (("rk4", rk4), ("euler", euler)):
        EnvConfig(dt_s=0.999 * b, integrator=method)
        with pytest.raises(ValueError, match="largest stable"):
            EnvConfig(dt_s=1.001 * b, integrator=method)
        assert stability.is_stable(VehicleParams(), LowLevelParams(), method, 0.99 * b, 2.4, 1.0)
        assert not stability.is_stable(VehicleParams(), LowLevelParams(), method, 1.01 * b, 2.4, 1.0)


def test_bound_depends_on_vehicle_and_controller():
    # a faster yaw loop needs a shorter period: the bound is computed, not a constant
    fast = LowLevelParams(tau_r_s=0.1)
    assert max_stable_dt(VehicleParams(), fast, "euler") < max_stable_dt(method="euler")
    with pytest.raises(ValueError, match="largest stable"):
        EnvConfig(lowlevel=LowLevelParams(tau_r_s=0.01))


def test_stability_criteria_documented_mechanisms():
    # (a) at the trim points: RK4 with the held thrust loses stability at full speed and full turn
    states, commands = stability.operating_envelope(VehicleParams(), 2.4, 1.0)
    b = max_stable_dt(method="rk4")
    rho = stability.spectral_radius(VehicleParams(), LowLevelParams(), "rk4", 1.02 * b, states, commands)
    worst = states[np.argmax(rho), 3:]
    assert rho.max() > 1.0 and worst[0] == 2.4 and abs(worst[2]) == 1.0
    # (b) Euler: the yaw loop overshoots beyond the turn rate the thrusters can hold once dt > ~tau_r
    e = max_stable_dt(method="euler")
    assert stability.spectral_radius(VehicleParams(), LowLevelParams(), "euler", 1.02 * e, states, commands).max() < 1
    assert not stability.stays_holdable(VehicleParams(), LowLevelParams(), "euler", 1.02 * e, 2.4, 1.0)
    u_min, u_max, r_max = stability.holdable_limits(VehicleParams(), LowLevelParams())
    assert u_min < 0.0 < 2.4 < u_max and 1.0 < r_max < 1.1


def test_stability_check_is_computed_once_per_model():
    # Every EnvConfig checks its dt against the model's bound: the bound is computed once, then cached.
    max_stable_dt.cache_clear()
    EnvConfig()
    first = max_stable_dt.cache_info()
    for _ in range(200):
        EnvConfig()
    after = max_stable_dt.cache_info()
    assert first.misses == 1 and after.misses == 1 and after.hits == first.hits + 200


def test_config_with_overrides_messages():
    with pytest.raises(TypeError, match="unknown environment option"):
        config_with_overrides("sim2", {"dt": 0.1})
    with pytest.raises(ValueError, match=r"dt_s must be a finite number > 0, got nan"):
        config_with_overrides("sim2", {"dt_s": NAN})
    with pytest.raises(ValueError, match="sim must be one of"):
        config_with_overrides("sim9", {})


def test_replace_revalidates():
    with pytest.raises(ValueError, match="dt_s"):
        dataclasses.replace(EnvConfig(), dt_s=math.inf)
