"""The sim2sim waypoint tracker: linear verification, its power to fail, and tracking in sim2.

The paper's sim2sim tracker reaches < 0.2 m tracking error; the tests hold ours
to that on scenarios 1-5 with the default current, behind the APF expert and
behind a rate-limited pursuit, and check that the verification catches a
wrong gain and a wrong model.
"""
import dataclasses

import numpy as np
import pytest

from fisher import make_env
from fisher.dynamics.current import CurrentParams
from fisher.dynamics.fossen import closed_loop_model
from fisher.data.rollout import rollout
from fisher.experts.apf import APFPolicy
from fisher.dynamics.angles import wrap_angle
from fisher.experts.pursuit import PursuitPolicy
from fisher.experts.sim2sim import Sim2SimPolicy
from fisher.experts.tracker import (TrackerConfig, WaypointTracker, equilibrium, equilibrium_thrust,
                                    verify_tracker)

TRANSIENT_S = 5.0  # excluded from the RMS: the AUVs start at rest, facing +x, whatever the current


class LimitedPursuit:
    """Pursuit (sim1 "velocity" mode) through a unicycle with rate limits: a reference a Fossen AUV can fly.

    Raw pursuit jumps to v_max and turns instantly; this harness caps the speed
    at 2.0 m/s, the acceleration at 0.3 m/s^2, the turn rate at 0.6 rad/s and
    its change at 1 rad/s^2.
    """

    name = "pursuit-limited"

    def __init__(self, speed_cap=2.0, accel=0.3, turn_rate=0.6, turn_accel=1.0, k_heading=1.5):
        self.inner = PursuitPolicy()
        self.speed_cap, self.accel, self.turn_rate, self.turn_accel, self.k = (speed_cap, accel, turn_rate,
                                                                               turn_accel, k_heading)

    def reset(self, env):
        self.inner.reset(env)
        self.dt = env.config.dt_s
        w = env.world()
        n = len(w.auv_state)
        self.speed, self.heading, self.omega = np.zeros(n), w.auv_state[:, 2].copy(), np.zeros(n)

    def act(self, obs, world):
        vd = self.inner.act(obs, world)
        dt = self.dt
        sd = np.minimum(np.hypot(vd[:, 0], vd[:, 1]), self.speed_cap)
        self.speed = np.clip(sd, self.speed - self.accel * dt, self.speed + self.accel * dt)
        wd = np.clip(self.k * wrap_angle(np.arctan2(vd[:, 1], vd[:, 0]) - self.heading), -self.turn_rate,
                     self.turn_rate)
        self.omega = np.clip(wd, self.omega - self.turn_accel * dt, self.omega + self.turn_accel * dt)
        self.heading = self.heading + self.omega * dt
        return self.speed[:, None] * np.stack([np.cos(self.heading), np.sin(self.heading)], axis=1)


@pytest.fixture(scope="module")
def tracker():
    return WaypointTracker()


@pytest.fixture(scope="module")
def report(tracker):
    return verify_tracker(tracker)


# ------------------------------------------------------------ design pieces
def test_equilibrium_is_a_steady_circle_of_the_closed_loop_model():
    """The feed-forward point: u, v, r constant and the course along the reference, in the CasADi model."""
    f = closed_loop_model().f
    for V, w in [(0.3, 0.8), (1.2, 0.0), (1.2, -0.5), (2.1, 0.4)]:
        u, v, drift = (float(q) for q in equilibrium(V, w))
        xdot = np.array(f([0, 0, -drift, u, v, w], [u, w], [0, 0])).ravel()
        assert np.allclose(xdot[3:], 0.0, atol=1e-5)  # m/s^2, rad/s^2: the fixed point is iterated
        assert xdot[2] == pytest.approx(w)
        assert np.hypot(xdot[0], xdot[1]) == pytest.approx(V, rel=1e-6)
        assert np.arctan2(xdot[1], xdot[0]) == pytest.approx(0.0, abs=1e-6)  # course 0 = reference course
    # Turning at speed costs thrust: the sway the Munk moment causes is dragged along.
    X_straight, _ = equilibrium_thrust(*equilibrium(1.5, 0.0)[:2], 0.0)
    X_turn, _ = equilibrium_thrust(*equilibrium(1.5, 0.8)[:2], 0.8)
    assert X_turn > X_straight + 5.0


def test_schedule_is_stable_at_every_node(tracker):
    s = tracker.schedule
    assert s.gains.shape == (len(s.speeds_mps), len(s.turn_fractions), 2, 8)
    assert np.all(s.closed_loop_radius < 1.0)
    # The flyable turn rate shrinks with speed: thrust runs out at v_max.
    assert s.omega_max_radps[0] == pytest.approx(0.85) and s.omega_max_radps[-1] < 0.3


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="cross_scale_m"):
        TrackerConfig(cross_scale_m=0.0)
    with pytest.raises(ValueError, match="n_turn_nodes"):
        TrackerConfig(n_turn_nodes=10)
    with pytest.raises(ValueError, match="speeds_mps"):
        TrackerConfig(speeds_mps=(1.0, 0.5))


def test_commands_stay_in_the_action_box(tracker):
    rng = np.random.default_rng(0)
    n = 64
    state = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 2.4, n),
                             rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n)])
    tracker.reset(n)
    for _ in range(3):
        a = tracker.act(state, rng.normal(0, 1, (n, 2)), rng.uniform(-5, 5, (n, 2)), rng.normal(0, 1.5, (n, 2)),
                        rng.normal(0, 1, (n, 2)))
        assert a.shape == (n, 2) and np.isfinite(a).all()
        assert np.all((a[:, 0] >= 0) & (a[:, 0] <= 2.4) & (np.abs(a[:, 1]) <= 1.0))


# ------------------------------------------------------------- verification
def test_verification_passes_on_the_grid(report):
    """(a) linear closed loop stable, (b) nonlinear response within 30 % of the linear one, 0.1 m / 0.02 rad."""
    print("\n" + report.summary())
    assert report.ok
    assert report.n_checked >= 55  # most of the 8 x 11 grid; not a vacuous pass
    assert report.min_margin > 0.005
    # Everything a REMUS 100 can fly with headroom is checked: up to 1.5 m/s at 0.8 rad/s.
    for p in report.points:
        if p.speed_mps <= 1.5 + 1e-9 and abs(p.turn_rate_radps) <= 0.8 + 1e-9:
            assert p.checked, p


def test_nonlinear_deviation_is_nonlinearity_not_model_error(tracker):
    """At a tenth of the perturbation the nonlinear model follows the linear one within 5 %."""
    small = verify_tracker(tracker, cross_track_m=0.01, heading_rad=0.002, rel_tol=0.05)
    print(f"\nmax rel. error at 0.01 m / 0.002 rad: {small.max_rel_error:.4f}")
    assert small.ok


def test_negated_gain_fails_verification(tracker):
    s = tracker.schedule
    bad = WaypointTracker(schedule=dataclasses.replace(s, gains=-s.gains))
    rep = verify_tracker(bad)
    assert not rep.ok
    checked = [p for p in rep.points if p.checked]
    assert checked and all(not p.stable and p.spectral_radius > 1.0 for p in checked)


class _NoSideslip(WaypointTracker):
    """A plausible bug: the feed-forward ignores the sideslip in turns (heading = course, u = V)."""

    def equilibrium(self, speed_mps, turn_rate_radps):
        V = np.asarray(speed_mps, float)
        return V, np.zeros_like(V), np.zeros_like(V)


def test_wrong_model_fails_the_nonlinear_check(tracker):
    """Same gains, so (a) passes; but the runtime no longer matches the linearised model, and (b) says so."""
    rep = verify_tracker(_NoSideslip(schedule=tracker.schedule))
    assert not rep.ok
    checked = [p for p in rep.points if p.checked]
    assert all(p.stable for p in checked)
    assert all(not p.matches for p in checked if abs(p.turn_rate_radps) >= 0.4)
    assert all(p.matches for p in checked if p.turn_rate_radps == 0.0)  # no sideslip on straight lines


# ------------------------------------------------------------ sim2 tracking
def _tracking_rms(scenario, reference, n_agents=2, seed=0, tracker_config=TrackerConfig(), **env_overrides):
    env = make_env(scenario, n_agents, sim="sim2", seed=seed, **env_overrides)
    policy = Sim2SimPolicy(reference, WaypointTracker.for_env(env, tracker_config))
    rec = rollout(env, policy, seed=seed)
    err = rec.extras["tracking_error_m"]
    assert err.shape == (len(rec.actions), n_agents)
    skip = int(round(TRANSIENT_S / env.config.dt_s))
    return float(np.sqrt(np.mean(err[skip:] ** 2))), float(err[skip:].max()), rec


@pytest.mark.parametrize("reference", ["apf", "pursuit-limited"])
@pytest.mark.parametrize("scenario", ["1", "2", "3", "4", "5"])
def test_tracking_error_below_paper_figure(scenario, reference):
    """sim2 (default current, sonar noise), seed 0, N = 2: RMS tracking error < 0.2 m.

    The RMS is over every AUV and every step after the first 5 s: the AUVs
    start at rest facing +x, and need a moment to turn into the current and
    reach the particles' speed.  References: the APF expert as it is, and
    pursuit through a rate-limited unicycle (raw pursuit jumps to v_max and
    turns instantly, which no vehicle can follow).
    """
    ref = APFPolicy() if reference == "apf" else LimitedPursuit()
    rms, peak, rec = _tracking_rms(scenario, ref)
    print(f"\nscenario {scenario}, sim2sim-{reference}: tracking RMS {rms:.4f} m, peak {peak:.3f} m "
          f"after {TRANSIENT_S:g} s, {len(rec.actions)} steps, {rec.termination_reason}")
    assert rms < 0.2


def test_tracking_under_strong_current():
    """0.5 m/s (a third of the cruise speed), varying by 0.1 m/s: the current estimate keeps it well inside 0.2 m."""
    cur = CurrentParams(mean_speed_mps=0.5, sigma_mps=0.1, time_constant_s=20.0)
    rms, peak, _ = _tracking_rms("3", LimitedPursuit(), current=cur)
    print(f"\nstrong current: RMS {rms:.4f} m, peak {peak:.3f} m")
    assert rms < 0.1


def test_integral_action_alone_compensates_the_default_current():
    rms, peak, _ = _tracking_rms("3", LimitedPursuit(), tracker_config=TrackerConfig(estimate_current=False))
    print(f"\nintegrators only: RMS {rms:.4f} m, peak {peak:.3f} m")
    assert rms < 0.2


# --------------------------------------------------------------- the policy
def test_reference_is_the_sim1_episode_of_the_same_seed():
    """The tracked reference is exactly what the reference policy does in sim1 with the same seed."""
    env = make_env("2", 2, sim="sim2", seed=4)
    pol = Sim2SimPolicy(LimitedPursuit())
    assert pol.name == "sim2sim-pursuit-limited"
    rec = rollout(env, pol, seed=4)
    rec1 = rollout(make_env("2", 2, sim="sim1", seed=4), LimitedPursuit(), seed=4)
    ref = rec.extras["reference_xy"]
    T = min(len(ref), len(rec1.auv_state))
    assert T > 1000
    assert np.allclose(ref[:T], rec1.auv_state[:T, :, :2])
    assert np.all(rec.extras["tracking_error_m"][0] == 0.0)  # same start


def test_reference_moves_with_the_target_after_sim1_ends():
    env = make_env("1", 2, sim="sim2", seed=0)
    obs, _ = env.reset(seed=0)
    pol = Sim2SimPolicy(LimitedPursuit())
    pol.reset(env)
    world = env.world()
    for _ in range(20):
        act = pol.act(obs, world)
        env.step({a: act[i] for i, a in enumerate(env.possible_agents)})
        world = env.world()
    pol.sim1.agents = []  # as if sim1 had ended in a collision
    for _ in range(5):
        act = pol.act(obs, world)
        assert np.allclose(pol._refs[-1] - pol._refs[-2], env.config.dt_s * world.target_vel)
        env.step({a: act[i] for i, a in enumerate(env.possible_agents)})
        world = env.world()


def test_policy_checks_its_use():
    pol = Sim2SimPolicy(LimitedPursuit())
    with pytest.raises(ValueError, match="sim2"):
        pol.reset(make_env("1", 2, sim="sim1", seed=0))
    env = make_env("1", 2, sim="sim2", seed=0)
    obs, _ = env.reset(seed=0)
    pol.reset(env)
    pol.act(obs, env.world())
    with pytest.raises(RuntimeError, match="once per step"):
        pol.act(obs, env.world())  # same step twice
