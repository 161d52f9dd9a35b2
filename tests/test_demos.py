"""Demonstration datasets: round trip, MDP view, bad files."""
import json

import numpy as np
import pytest

from fisher import make_env
from fisher.data.dataset import load_dataset, record_dataset, save_dataset
from fisher.experts.pursuit import PursuitPolicy
from fisher.sim.reward import reward_from_terms


@pytest.fixture(scope="module")
def dataset():
    return record_dataset(make_env("2", 2, sim="sim2", randomize=True), PursuitPolicy(), [0, 1],
                                 scenario="2", expert="pursuit", randomize=True, progress=False)


def test_round_trip_is_exact(dataset, tmp_path):
    p = save_dataset(dataset, tmp_path / "d.npz")
    back = load_dataset(p)
    assert back.metadata == dataset.metadata
    assert back.metadata["seeds"] == [0, 1] and back.metadata["obs_dim"] == 12
    for a, b in zip(dataset.episodes, back.episodes):
        for key, value in a.to_arrays().items():
            np.testing.assert_array_equal(value, b.to_arrays()[key])
    assert not [f for f in tmp_path.iterdir() if f.name != "d.npz"]  # no temporary file left


def test_randomised_episodes_differ(dataset):
    a, b = dataset.episodes
    assert not np.array_equal(a.target_pos[:50], b.target_pos[:50])


def test_transitions_view(dataset):
    for setting in ("cooperative", "mixed", "split"):
        t = dataset.transitions(setting)
        M = sum(r.n_steps for r in dataset.episodes)
        assert t["obs"].shape == (M, 2, 12) and t["next_obs"].shape == (M, 2, 12)
        T0 = dataset.episodes[0].n_steps
        np.testing.assert_array_equal(t["obs"][1:T0], t["next_obs"][:T0 - 1])
        terms = np.concatenate([r.reward_terms for r in dataset.episodes])
        np.testing.assert_allclose(t["rewards"], reward_from_terms(terms, setting, 2))
        ends = np.flatnonzero(t["terminated"] | t["truncated"])
        assert list(ends) == list(np.cumsum([r.n_steps for r in dataset.episodes]) - 1)
    with pytest.raises(ValueError, match="setting"):
        dataset.transitions("selfish")


def test_observations_match_the_env(dataset):
    env = make_env("2", 2, sim="sim2", randomize=True)
    obs, _ = env.reset(seed=1)
    np.testing.assert_array_equal(np.stack(list(obs.values())), dataset.episodes[1].extras["observations"][0])


def _rewrite(src, dst, edit):
    raw = dict(np.load(src, allow_pickle=False))
    edit(raw)
    np.savez(dst, **raw)


def _zero_steps(raw):
    """Cut episode 0 to T = 0 (only its initial state), consistently in every array."""
    T = raw["ep00000__actions"].shape[0]
    for key in [k for k in raw if k.startswith("ep00000__") and raw[k].ndim > 0]:
        if raw[key].shape[0] == T + 1:
            raw[key] = raw[key][:1]
        elif raw[key].shape[0] == T:
            raw[key] = raw[key][:0]


def test_bad_files_are_rejected_with_a_clear_message(dataset, tmp_path):
    good = save_dataset(dataset, tmp_path / "good.npz")
    cases = {
        "version": (lambda r: r.__setitem__("dataset_schema_version", np.array(7)), "dataset_schema_version"),
        "nometa": (lambda r: r.pop("metadata"), "metadata"),
        "badjson": (lambda r: r.__setitem__("metadata", np.array("{not json")), "JSON"),
        "count": (lambda r: r.__setitem__("metadata", np.array(json.dumps(dict(dataset.metadata, n_episodes=3)))),
                  "episodes"),
        "obs": (lambda r: r.__setitem__("ep00001__extra__observations", r["ep00001__extra__observations"][:, :, :5]),
                "observations"),
        "rewards": (lambda r: r.__setitem__("ep00000__extra__rewards_all_settings",
                                            r["ep00000__extra__rewards_all_settings"] + 1.0), "disagree"),
        "shape": (lambda r: r.__setitem__("ep00000__auv_state", r["ep00000__auv_state"][:, :, :4]), "auv_state"),
        "stray": (lambda r: r.__setitem__("junk", np.zeros(3)), "unexpected key"),
        "n_episodes_type": (lambda r: r.__setitem__("metadata", np.array(json.dumps(dict(dataset.metadata,
                                                                                     n_episodes="2")))),
                            "'n_episodes' must be an integer"),
        "seeds_count": (lambda r: r.__setitem__("metadata", np.array(json.dumps(dict(dataset.metadata, seeds=[0])))),
                        "'seeds' must hold"),
        "meta_list": (lambda r: r.__setitem__("metadata", np.array("[1, 2]")), "JSON object"),
        "zero_steps": (_zero_steps, "0 steps"),
        "own_rewards": (lambda r: r.__setitem__("ep00001__rewards", r["ep00001__rewards"] * 0.5), "'rewards' disagree"),
        "dt": (lambda r: r.__setitem__("metadata", np.array(json.dumps(dict(dataset.metadata, dt_s=0.5)))),
               "dt_s = 0.08 disagrees"),
        "obs_dtype": (lambda r: r.__setitem__("ep00000__extra__observations",
                                              r["ep00000__extra__observations"] > 0), "finite floats"),
    }
    for name, (edit, message) in cases.items():
        p = tmp_path / f"{name}.npz"
        _rewrite(good, p, edit)
        with pytest.raises(ValueError, match=message):
            load_dataset(p)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:5000])
    with pytest.raises(ValueError, match="truncated.npz"):
        load_dataset(truncated)
    pickled = tmp_path / "pickled.npz"
    raw = dict(np.load(good, allow_pickle=False))
    raw["metadata"] = np.array([{"evil": 1}], dtype=object)
    np.savez(pickled, **raw)
    with pytest.raises(ValueError, match="pickle"):
        load_dataset(pickled)
    with pytest.raises(FileNotFoundError):
        load_dataset(tmp_path / "missing.npz")


def test_dataset_needs_observations():
    from fisher.data.rollout import rollout
    from fisher.data.dataset import make_dataset
    rec = rollout(make_env("1", 2, sim="sim1"), PursuitPolicy(), seed=0)
    with pytest.raises(ValueError, match="observations"):
        make_dataset([rec], scenario="1", expert="pursuit", randomize=False)


def test_a_dataset_of_mismatched_records_is_refused_before_it_is_written():
    from fisher.data.dataset import make_dataset
    from fisher.data.rollout import rollout
    recs = [rollout(make_env("1", n, sim="sim1"), PursuitPolicy(), seed=0, record_observations=True) for n in (2, 3)]
    with pytest.raises(ValueError, match="same n_agents"):
        make_dataset(recs, scenario="1", expert="pursuit", randomize=False)
    make_dataset(recs[:1], scenario="1", expert="pursuit", randomize=False)


def test_an_interrupted_recording_leaves_a_valid_dataset(tmp_path, monkeypatch, capsys):
    """Ctrl-C during `fisher demos` keeps the finished episodes in a loadable file; exit code 130."""
    import fisher.data.dataset as dataset_module
    from fisher.cli import main
    real_rollout, calls = dataset_module.rollout, []

    def interrupted_rollout(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_rollout(*args, **kwargs)

    monkeypatch.setattr(dataset_module, "rollout", interrupted_rollout)
    out = tmp_path / "demos"
    code = main(["demos", "--scenario", "1", "--agents", "2", "--episodes", "5", "--expert", "pursuit",
                 "--nominal", "--out", str(out), "--quiet"])
    assert code == 130
    ds = load_dataset(out / "demos_1_n2_pursuit.npz")
    assert ds.metadata["n_episodes"] == 2 and ds.metadata["seeds"] == [0, 1]
    assert [f.name for f in out.iterdir()] == ["demos_1_n2_pursuit.npz"]  # no temporary file, no plot
    assert "holds the 2 episode(s)" in capsys.readouterr().err


def test_a_diverged_episode_stops_the_recording_and_stays_out_of_the_file(tmp_path, monkeypatch, capsys):
    import fisher.data.dataset as dataset_module
    from fisher.cli import main
    real_rollout, calls = dataset_module.rollout, []

    def diverging_rollout(*args, **kwargs):
        rec = real_rollout(*args, **kwargs)
        calls.append(1)
        if len(calls) == 2:
            rec.termination_reason = "numerical_divergence"
        return rec

    monkeypatch.setattr(dataset_module, "rollout", diverging_rollout)
    out = tmp_path / "demos"
    code = main(["demos", "--scenario", "1", "--agents", "2", "--episodes", "4", "--expert", "pursuit",
                 "--nominal", "--out", str(out), "--quiet"])
    assert code == 1 and len(calls) == 2  # stopped at once, not after every seed
    ds = load_dataset(out / "demos_1_n2_pursuit.npz")
    assert ds.metadata["seeds"] == [0]  # the diverged episode is not in it
    err = capsys.readouterr().err
    assert "diverged" in err and "holds the 1 episode(s)" in err


def test_a_recording_is_kept_only_if_it_is_the_one_asked_for(dataset, tmp_path):
    from fisher.data.dataset import holds_episodes
    path = save_dataset(dataset, tmp_path / "d.npz")
    m = dataset.metadata
    assert not holds_episodes(tmp_path / "none.npz", 2)
    assert holds_episodes(path, m["n_episodes"], seeds=m["seeds"], scenario=m["scenario"],
                          n_agents=m["n_agents"], expert=m["expert"])
    assert not holds_episodes(path, m["n_episodes"] + 1)  # an interrupted recording
    assert not holds_episodes(path, m["n_episodes"], seeds=[s + 10 for s in m["seeds"]])
    assert not holds_episodes(path, m["n_episodes"], expert="someone else")
    assert not holds_episodes(path, m["n_episodes"], n_agents=m["n_agents"] + 1)
