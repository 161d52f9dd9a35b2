"""DART demonstrations: noise on the executed action, the expert's clean action as the label."""
import numpy as np
import pytest

from fisher import make_env
from fisher.data.dataset import load_dataset, record_dataset, relabelled
from fisher.data.rollout import rollout
from fisher.experts.dart import NoisyExpert
from fisher.experts.pursuit import PursuitPolicy


class _Remembering:
    """Pursuit, remembering every action it returned."""
    name = "pursuit"

    def __init__(self):
        self.inner, self.returned = PursuitPolicy(), []

    def reset(self, env):
        self.inner.reset(env)

    def act(self, obs, world):
        a = np.asarray(self.inner.act(obs, world), float)
        self.returned.append(a.copy())
        return a


def _record(sigma, seed=3):
    env = make_env("1", 2, sim="sim2", randomize=True)
    expert = _Remembering()
    ds = record_dataset(env, NoisyExpert(expert, sigma), [seed], scenario="1", expert="pursuit", randomize=True,
                        progress=False, labels="expert_action")
    space = env.action_space(env.possible_agents[0])
    return ds.episodes[0], np.clip(np.stack(expert.returned), space.low, space.high), space


def test_labels_are_the_experts_clean_actions_and_the_applied_ones_carry_the_noise():
    sigma = 0.3
    rec, clean, space = _record(sigma)
    np.testing.assert_allclose(rec.actions, clean)
    applied = rec.extras["applied_action"]
    assert applied.shape == rec.actions.shape and "expert_action" not in rec.extras
    assert np.all(applied >= space.low - 1e-9) and np.all(applied <= space.high + 1e-9)
    # Where the box did not clip, the noise is Gaussian with sigma times the half range.
    half = (space.high - space.low) / 2.0
    inside = (applied > space.low + 1e-6) & (applied < space.high - 1e-6)
    for k in range(2):
        d = (applied - clean)[..., k][inside[..., k]]
        assert d.size > 500
        assert abs(d.std() / half[k] - sigma) < 0.05 and abs(d.mean() / half[k]) < 0.05


def test_no_noise_labels_what_was_applied_and_a_seed_repeats_its_noise():
    rec0, clean0, _ = _record(0.0)
    np.testing.assert_allclose(rec0.extras["applied_action"], rec0.actions, atol=1e-12)
    a, _, _ = _record(0.3, seed=3)
    b, _, _ = _record(0.3, seed=3)
    c, _, _ = _record(0.3, seed=4)
    np.testing.assert_array_equal(a.extras["applied_action"], b.extras["applied_action"])
    n = min(a.n_steps, c.n_steps)
    assert not np.allclose(a.extras["applied_action"][:n], c.extras["applied_action"][:n])


def test_bad_sigma_and_bad_labels_are_refused():
    for bad in (-0.1, 1.5, float("nan"), True, "0.3"):
        with pytest.raises(ValueError, match=r"sigma must be a number in \[0, 1\]"):
            NoisyExpert(PursuitPolicy(), bad)
    env = make_env("1", 2, sim="sim1")
    rec = rollout(env, PursuitPolicy(), seed=0)
    with pytest.raises(ValueError, match="labels: the episode's extras hold no 'expert_action'"):
        relabelled(rec, "expert_action")
    rec.extras["expert_action"] = np.zeros((rec.n_steps, 2, 3))
    with pytest.raises(ValueError, match=r"labels: extras\['expert_action'\] has shape"):
        relabelled(rec, "expert_action")


def test_the_command_line_writes_a_dart_dataset(tmp_path):  # a bad sigma: test_cli's bad-input cases
    from fisher.cli import main
    out = tmp_path / "demos"
    assert main(["demos", "--scenario", "1", "--agents", "2", "--episodes", "1", "--expert", "pursuit",
                 "--action-noise", "0.2", "--out", str(out), "--quiet"]) == 0
    ds = load_dataset(out / "demos_1_n2_pursuit_dart0.2.npz")
    ep = ds.episodes[0]
    assert ds.metadata["expert"] == "pursuit" and ep.extras["applied_action"].shape == ep.actions.shape
    assert not np.allclose(ep.extras["applied_action"], ep.actions)
