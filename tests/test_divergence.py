"""A diverging simulation never passes for an episode: the kernel ends it with
its own status, keeps the state finite, and the dt bound predicts when that
happens."""
import numpy as np
import pytest

from fisher.dynamics.discretize import step_auvs
from fisher.dynamics.stability import max_stable_dt
from fisher.sim import kernel as K
from fisher.sim.batch import BatchEnv
from fisher.sim.config import EnvConfig, config_with_overrides
from fisher.sim.env import TrackingEnv
from fisher.sim.names import STATUS_NAMES, TERMINAL_REASONS, TERMINATION_REASONS
from fisher.sim.record import RecordBuilder


def unchecked_config(**kw) -> EnvConfig:
    """A sim2 config with a dt the validation would refuse (for forcing divergence)."""
    dt = kw.pop("dt_s")
    cfg = config_with_overrides("sim2", kw)
    object.__setattr__(cfg, "dt_s", dt)  # frozen dataclass: bypass __post_init__ on purpose
    return cfg


def test_status_names():
    assert "numerical_divergence" in STATUS_NAMES
    assert "numerical_divergence" in TERMINAL_REASONS and "numerical_divergence" in TERMINATION_REASONS
    assert STATUS_NAMES[K.STATUS_DIVERGED] == "numerical_divergence"
    assert K.STATUS_DIVERGED != K.STATUS_LOST


def full_turns(rng, b, n, k):
    """Full speed, full turn rate, changing side every 40 steps, per row a phase."""
    a = np.empty((b, n, 2))
    a[..., 0] = 2.4
    a[..., 1] = np.where(((k + 7 * np.arange(b)[:, None]) // 40) % 2, 1.0, -1.0)
    a[..., 1] *= rng.uniform(0.6, 1.0, (b, n))
    return a


def test_well_above_the_bound_the_episode_ends_as_numerical_divergence():
    dt = 2.0 * max_stable_dt(method="rk4")
    cfg = unchecked_config(dt_s=dt)
    env = BatchEnv("1", 3, 4, cfg)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    done = np.zeros(4, dtype=bool)
    for k in range(100):
        obs, rew, term, trunc, info = env.step(full_turns(rng, 4, 3, k))
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
        assert np.isfinite(env.auv).all() and np.isfinite(env.vel_xy).all()
        newly = term & ~done
        assert np.all(info["status"][newly] == K.STATUS_DIVERGED)
        done |= term
        if done.all():
            break
    assert done.all(), "every row diverges within 100 steps of 2x the bound"
    assert not trunc.any()
    # a diverged row is frozen like any terminated row
    before = env.auv.copy()
    _, rew, term, _, info = env.step(np.zeros((4, 3, 2)))
    np.testing.assert_array_equal(env.auv, before)
    assert term.all() and not rew.any() and not info["stepped"].any()
    # the kept state is physical: speeds within the divergence limit
    assert np.abs(env.auv[..., 3:5]).max() <= K.DIVERGENCE_FACTOR * (cfg.v_max_mps + 1.0)


def test_tracking_env_reports_the_reason_with_finite_observations():
    cfg = unchecked_config(dt_s=1.0)  # the case: rk4 at dt = 1 s
    env = TrackingEnv("2", 2, cfg, seed=3)
    obs, _ = env.reset()
    for k in range(50):
        obs, rew, term, trunc, infos = env.step({a: np.array([2.4, 1.0]) for a in env.possible_agents})
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())
        if any(term.values()):
            break
    reason = getattr(env, "termination_reason", None)
    if reason is None:  # older infos carry the name
        reason = infos["auv_0"]["termination_reason"]
    assert reason == "numerical_divergence", reason
    assert all(term.values()) and not any(trunc.values())
    world = env.world()
    assert np.isfinite(world.auv_state).all() and np.isfinite(world.auv_vel_xy).all()
    assert env.agents == []


def test_a_diverged_episode_is_a_valid_record():
    b = RecordBuilder(1.0, "2", 3, "sim2", "cooperative", "pursuit", np.zeros((0, 3)))
    b.add_state(np.zeros((2, 6)), np.zeros((2, 2)), np.zeros(2), np.zeros(2), 0.0)
    b.add_step(np.zeros((2, 2)), np.zeros(2), np.zeros((2, 4)))
    b.add_state(np.zeros((2, 6)), np.zeros((2, 2)), np.zeros(2), np.zeros(2), 1.0)
    rec = b.finish(terminated=True, truncated=False, reason="numerical_divergence")
    assert rec.termination_reason == "numerical_divergence"


def test_a_bit_below_the_bound_the_kernel_stays_finite():
    dt = 0.95 * max_stable_dt(method="rk4")
    cfg = config_with_overrides("sim2", {"dt_s": dt, "lost_time_s": 3600.0, "auv_collision_distance_m": 0.0})
    env = BatchEnv("1", 3, 8, cfg)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for k in range(250):  # the whole episode (scenario 1: 68 s)
        obs, _, term, trunc, info = env.step(full_turns(rng, 8, 3, k) * [[[rng.uniform(0.2, 1.0), 1.0]]])
        assert not np.any(info["status"] == K.STATUS_DIVERGED)
        assert np.isfinite(obs).all()
        if (term | trunc).all():
            break
    assert np.abs(env.auv[..., 3:]).max() < 5.0


def _simulate(dt, method, commands, seconds=120.0):
    """Nonlinear closed-loop AUVs (the kernel's step, in numpy): steps until divergence, or None."""
    x = np.zeros((commands.shape[0], 6))
    for k in range(int(seconds / dt)):
        with np.errstate(all="ignore"):
            x = step_auvs(x, commands[:, (k * 8 // max(int(8.0 / dt), 1)) % commands.shape[1]], (0.1, 0.05), dt,
                          method)
        if not np.isfinite(x).all() or np.abs(x[:, 3:]).max() > 1e3:
            return k
    return None


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_the_bound_predicts_divergence(method):
    """A dt a bit below the computed bound simulates finite under hard manoeuvres;
    one well above (twice) diverges within a few steps."""
    rng = np.random.default_rng(2)
    # 32 AUVs, each a sequence of 8 commands (full turns both ways, stops, random), 8 s each
    cmd = np.stack([rng.uniform(0, 2.4, (32, 8)), rng.choice([-1.0, 1.0], (32, 8)) * rng.uniform(0.3, 1, (32, 8))],
                   axis=-1)
    cmd[0, :, 0], cmd[0, :, 1] = 2.4, np.tile([1.0, -1.0], 4)
    cmd[1, :, 0], cmd[1, :, 1] = np.tile([0.0, 2.4], 4), 1.0
    bound = max_stable_dt(method=method)
    assert _simulate(0.95 * bound, method, cmd) is None
    k = _simulate(2.0 * bound, method, cmd)
    assert k is not None and k < 50
