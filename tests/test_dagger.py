"""DAgger relabelling: the learner drives, another controller's actions are the labels."""
import dataclasses

import numpy as np
import pytest

from fisher import make_env
from fisher.data.dataset import load_dataset, record_dataset
from fisher.data.rollout import rollout
from fisher.experts.dagger import Relabelled
from fisher.experts.mpc import MPCPolicy
from fisher.experts.pursuit import PursuitPolicy
from fisher.experts.safety import SafetyFilter
from fisher.sim.scenarios import get_scenario


class _Constant:
    """The same action for every AUV at every step (outside the box when asked)."""

    def __init__(self, action):
        self.name, self.action, self.resets = "constant", np.asarray(action, float), 0

    def reset(self, env):
        self.resets += 1
        self.n = len(env.possible_agents)

    def act(self, obs, world):
        return np.tile(self.action, (self.n, 1))


def test_the_driver_moves_the_episode_and_the_labeller_names_the_actions():
    env = make_env("1", 2, sim="sim1", randomize=True)
    space = env.action_space(env.possible_agents[0])
    labeller = _Constant([99.0, -99.0])  # far outside the box: the labels are clipped to it
    ds = record_dataset(env, Relabelled(PursuitPolicy(), labeller), [5], scenario="1", expert="x", randomize=True,
                        progress=False, labels="expert_action")
    rec = ds.episodes[0]
    plain = rollout(make_env("1", 2, sim="sim1", randomize=True), PursuitPolicy(), seed=5, record_observations=True)
    # The episode is the driver's own: same length, same states, same applied actions.
    assert rec.n_steps == plain.n_steps and labeller.resets == 1
    np.testing.assert_allclose(rec.extras["observations"], plain.extras["observations"])
    np.testing.assert_allclose(rec.extras["applied_action"], plain.actions)
    np.testing.assert_allclose(rec.actions, np.broadcast_to([space.high[0], space.low[1]], rec.actions.shape))


def test_the_filters_labels_say_which_barrier_changed_them_and_survive_the_file(tmp_path):
    # Pursuit knows nothing of obstacles or of the other AUVs: the filter corrects it round both.
    first_30s = dataclasses.replace(get_scenario("4"), name="4-first-30s", duration_s=30.0)  # round the first obstacle
    env = make_env(first_30s, 3, sim="sim2", randomize=True)
    ds = record_dataset(env, Relabelled(PursuitPolicy(), SafetyFilter(PursuitPolicy())), [400_000], scenario="4",
                        expert="x", randomize=True, progress=False, labels="expert_action", path=tmp_path / "d.npz")
    for rec in ds.episodes + load_dataset(tmp_path / "d.npz").episodes:
        barriers = rec.extras["label_barriers"]
        assert barriers.shape == (rec.n_steps, 3) and barriers.dtype == np.int8
        assert set(np.unique(barriers)) <= {0, 1, 2, 3}
        changed = np.any(np.abs(rec.actions - rec.extras["applied_action"]) > 1e-9, axis=-1)
        np.testing.assert_array_equal(changed, barriers != 0)  # a label differs exactly where a barrier acted
        assert np.any(barriers & 1)  # the obstacles' corrections are there
    plain = record_dataset(env, Relabelled(PursuitPolicy(), PursuitPolicy()), [3], scenario="4", expert="x",
                           randomize=True, progress=False, labels="expert_action")
    assert "label_barriers" not in plain.episodes[0].extras


def test_the_labeller_is_told_the_applied_action_and_mpc_measures_its_input_rate_from_it():
    class Told(_Constant):
        def reset(self, env):
            super().reset(env)
            self.told = []

        def observe_applied(self, action):
            self.told.append(action)

    env = make_env("1", 2, sim="sim2")
    labeller = Told([0.5, 0.0])
    relabel = Relabelled(_Constant([9.0, 0.3]), SafetyFilter(labeller))  # through a wrapper, too
    rec = rollout(env, relabel, seed=2)
    applied = np.array(labeller.told)
    assert len(applied) == rec.n_steps
    np.testing.assert_allclose(applied, np.tile([2.4, 0.3], (rec.n_steps, 2, 1)))  # the driver's, clipped

    mpc = MPCPolicy()
    env.reset(seed=2)
    relabel = Relabelled(_Constant([1.1, -0.2]), mpc)
    relabel.reset(env)
    relabel.act(None, env.world())
    np.testing.assert_allclose(mpc._a_prev, [[1.1, -0.2], [1.1, -0.2]])
    with pytest.raises(ValueError, match="shape"):
        mpc.observe_applied(np.zeros(2))


def test_a_labeller_of_another_shape_or_a_non_policy_is_refused():
    pol = Relabelled(PursuitPolicy(), _Constant([0.5, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"labeller's action has shape \(2, 3\), the driver's \(2, 2\)"):
        rollout(make_env("1", 2, sim="sim1"), pol, seed=0)
    with pytest.raises(TypeError, match="labeller must be a policy"):
        Relabelled(PursuitPolicy(), object())


def test_the_command_line_relabels_a_learned_policys_episode(tmp_path):
    from fisher.cli import main
    args = ["collect", "--policy", "madac:pretrained", "--scenario", "1", "--agents", "2", "--episodes", "1",
            "--seed", "7", "--quiet", "--out"]
    assert main(args + [str(tmp_path / "self.npz"), "--label-with", "madac:pretrained"]) == 0
    assert main(args + [str(tmp_path / "pursuit.npz"), "--label-with", "pursuit"]) == 0
    same = load_dataset(tmp_path / "self.npz").episodes[0]
    other = load_dataset(tmp_path / "pursuit.npz").episodes[0]
    # Labelled by itself, a deterministic policy's labels are what it applied ...
    np.testing.assert_allclose(same.actions, same.extras["applied_action"], atol=1e-6)
    # ... and another labeller changes the labels, not the episode.
    np.testing.assert_allclose(other.extras["observations"], same.extras["observations"])
    assert np.abs(other.actions - other.extras["applied_action"]).mean() > 0.05


def test_a_bad_labeller_is_refused_before_any_file(tmp_path):
    from fisher.cli import main
    out = tmp_path / "x.npz"
    code = main(["collect", "--policy", "madac:pretrained", "--scenario", "1", "--agents", "2", "--episodes", "1",
                 "--label-with", "no-such-controller", "--out", str(out), "--quiet"])
    assert code != 0 and not out.exists()


def test_a_labeller_that_flies_its_own_plan_is_refused(tmp_path, capsys):
    # sim2sim APF runs a sim1 episode of its own beside the sim2 one.  Asked about the states a learner
    # drove to, it steers back to that plan: measured as a labeller of a MAIGDT driver at N = 4, 82 % of
    # its turn rates were at the limit and its speeds at 0 or 2.4 m/s.
    from fisher.cli import main
    from fisher.policies import make_policy
    for spec in ("apf", "cbf:apf"):
        with pytest.raises(ValueError, match="flies a plan of its own"):
            Relabelled(PursuitPolicy(), make_policy(spec, "sim2"))
    Relabelled(PursuitPolicy(), SafetyFilter(PursuitPolicy()))  # a filter on a closed-loop policy labels
    out = tmp_path / "apf.npz"
    assert main(["collect", "--policy", "madac:pretrained", "--scenario", "1", "--agents", "2", "--episodes", "1",
                 "--label-with", "apf", "--out", str(out), "--quiet"]) == 2
    assert "--label-with 'apf': labeller sim2sim-apf flies a plan of its own" in capsys.readouterr().err
    assert not out.exists()


def test_a_conditioned_drivers_demonstration_goes_with_every_episode_and_survives_the_file(tmp_path):
    """What a demonstration-conditioned driver read is stored per episode (and read back), so that
    training on the labels can condition on it; a malformed one is refused before any episode."""
    demo = np.random.default_rng(0).normal(size=(30, 2, 4)).astype(np.float32)
    env = make_env("1", 2, sim="sim1", randomize=True)
    ds = record_dataset(env, Relabelled(PursuitPolicy(), PursuitPolicy(), conditioning=demo), [3, 4], scenario="1",
                        expert="x", randomize=True, progress=False, labels="expert_action", path=tmp_path / "d.npz")
    for rec in ds.episodes + load_dataset(tmp_path / "d.npz").episodes:
        np.testing.assert_array_equal(rec.extras["hindsight_observations"], demo)
    plain = record_dataset(env, Relabelled(PursuitPolicy(), PursuitPolicy()), [3], scenario="1", expert="x",
                           randomize=True, progress=False, labels="expert_action")
    assert "hindsight_observations" not in plain.episodes[0].extras
    for bad in (demo[0], demo[:1], np.full_like(demo, np.nan)):
        with pytest.raises(ValueError, match="conditioning must be finite states"):
            Relabelled(PursuitPolicy(), PursuitPolicy(), conditioning=bad)


def test_the_command_line_stores_a_maigdt_drivers_demonstration(tmp_path):
    from fisher.cli import main
    from fisher.policies import make_policy
    out = tmp_path / "m.npz"
    assert main(["collect", "--policy", "maigdt:pretrained", "--scenario", "1", "--agents", "2", "--episodes", "1",
                 "--label-with", "pursuit", "--quiet", "--out", str(out)]) == 0
    rec = load_dataset(out).episodes[0]
    shipped = make_policy("maigdt:pretrained")
    shipped.check_env(make_env("1", 2, sim="sim2"))
    np.testing.assert_array_equal(rec.extras["hindsight_observations"], shipped.demo)
