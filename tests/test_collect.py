"""fisher collect: a trained policy's episodes as a dataset in the demonstrations' format."""
import numpy as np
import pytest

from fisher.cli import main
from fisher.data.dataset import check_fits, load_dataset
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.sac import SACConfig
from fisher.learn.sac_ctde import SACCTDEConfig
from fisher.learn.train import TrainConfig, train


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ctde"
    cfg = TrainConfig(episodes=2, n_envs=2, warmup_steps=100, updates_per_step=1, eval_every=2, checkpoint_every=2,
                      eval_episodes=1, randomize=False)
    train(SACCTDEConfig(SACConfig(hidden=16, batch_size=32)), cfg, None, out,
          reference=NormalisedReward(random=-3000.0, expert=-50.0), progress=False)
    return out


def test_collect_writes_a_dataset_the_checked_loader_reads(run_folder, tmp_path, capsys):
    path = tmp_path / "offline.npz"
    assert main(["collect", "--policy", str(run_folder), "--scenario", "1", "--agents", "2", "--episodes", "2",
                 "--seed", "7", "--out", str(path), "--quiet"]) == 0
    ds = load_dataset(path)
    m = ds.metadata
    assert m["expert"] == f"sac-ctde:{run_folder}" and m["seeds"] == [7, 8] and m["n_agents"] == 2
    assert m["randomize"] is True
    for rec in ds.episodes:
        obs = rec.extras["observations"]
        assert obs.shape == (rec.n_steps + 1, 2, m["obs_dim"])
        assert np.isfinite(rec.actions).all()
    check_fits(ds, 2, m["obs_dim"])
    with pytest.raises(ValueError, match="3 AUVs"):
        check_fits(ds, 3, m["obs_dim"])
    with pytest.raises(ValueError, match="size 99"):
        check_fits(ds, 2, 99)


def test_collect_refuses_bad_input_before_writing(run_folder, tmp_path, capsys):
    taken = tmp_path / "taken.npz"
    taken.write_bytes(b"x")
    cases = [
        (["--agents", "3", "--out", str(tmp_path / "a.npz")], "N = 2"),
        (["--out", str(tmp_path / "b.txt")], ".npz"),
        (["--out", str(tmp_path / "missing" / "c.npz")], "does not exist"),
        (["--out", str(taken)], "exists"),
    ]
    for extra, message in cases:
        assert main(["collect", "--policy", str(run_folder), "--episodes", "1", *extra]) == 2, extra
        assert message in capsys.readouterr().err
    assert main(["collect", "--policy", f"madac:{run_folder}", "--out", str(tmp_path / "d.npz")]) == 2
    assert "not madac" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.npz"]


def test_evaluate_reports_each_episode_against_the_expert_on_the_same_seeds(run_folder, tmp_path, capsys):
    import json

    from fisher.learn.evaluate import policy_returns
    from fisher.policies import make_policy
    from fisher.sim.config import config_with_overrides

    out = tmp_path / "eval.json"
    assert main(["evaluate", "--policy", str(run_folder), "--agents", "2", "--episodes", "2", "--seed", "11",
                 "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert [e["seed"] for e in doc["episodes"]] == [11, 12] == [e["seed"] for e in doc["expert_episodes"]]
    assert doc["seeds"] == [11, 12]
    for e in doc["episodes"]:
        assert (e["reason"] == "time_limit") == (e["steps"] == e["max_steps"])
    mean = np.mean([e["return"] for e in doc["episodes"]])
    assert doc["normalised_reward"] == pytest.approx((mean - doc["random_return"])
                                                     / (doc["expert_return"] - doc["random_return"]))
    # The expert's returns are those of the same seeds in the same (randomised) layouts.
    cfg = config_with_overrides("sim2", {"randomize": True})
    expected = policy_returns(make_policy("apf"), "1", 2, cfg, [11, 12])
    np.testing.assert_allclose([e["return"] for e in doc["expert_episodes"]], expected)
    # Each episode carries the six metrics of its record (APF is deterministic: the same episode again).
    from fisher.data.rollout import rollout
    from fisher.eval.metrics import metrics
    from fisher.sim.env import make_env
    again = metrics(rollout(make_env("1", 2, randomize=True), make_policy("apf"), seed=12))
    assert {k: doc["expert_episodes"][1][k] for k in again} == pytest.approx(again)
    assert set(again) <= set(doc["episodes"][0])
    printed = capsys.readouterr().out
    assert "normalised reward" in printed and f"{doc['episodes'][1]['danger_time_s']:.2f}" in printed
    for extra, message in [(["--agents", "3"], "N = 2"), (["--out", str(tmp_path / "x.txt")], ".json"),
                           (["--expert", "nope"], "--expert")]:
        assert main(["evaluate", "--policy", str(run_folder), "--episodes", "1", *extra]) == 2, extra
        assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.json"]


def test_training_keeps_the_policy_of_its_best_evaluation(tmp_path):
    from fisher.learn.checkpoint import load_checkpoint
    from fisher.learn.policy import load_policy

    cfg = TrainConfig(episodes=3, n_envs=1, warmup_steps=100, updates_per_step=1, eval_every=1, checkpoint_every=3,
                      eval_episodes=1, randomize=False)
    rows = train(SACCTDEConfig(SACConfig(hidden=16, batch_size=32)), cfg, None, tmp_path / "run",
                 reference=NormalisedReward(random=-3000.0, expert=-50.0), progress=False)
    scores = [r["normalised_reward"] for r in rows]
    assert len(set(scores)) > 1  # the evaluations differ, so the choice matters
    best = int(np.argmax(scores))
    _, meta = load_checkpoint(tmp_path / "run" / "policy_best.safetensors", "policy")
    assert meta["episodes"] == rows[best]["episode"] and meta["normalised_reward"] == scores[best]
    assert load_policy(tmp_path / "run" / "policy_best.safetensors").meta["algorithm"] == "sac-ctde"
