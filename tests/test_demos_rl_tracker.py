"""fisher demos --tracker rl: the APF expert flown through the shipped RL sim2sim tracker."""
from fisher.cli import main
from fisher.data.dataset import load_dataset
from fisher.policies import make_policy


def test_demos_with_the_rl_tracker_record_apf_rl(tmp_path, capsys):
    out = tmp_path / "demos"
    assert main(["demos", "--scenario", "1", "--agents", "2", "--episodes", "1", "--tracker", "rl", "--out", str(out),
                 "--quiet"]) == 0
    ds = load_dataset(out / "demos_1_n2_apf-rl.npz")
    assert ds.metadata["expert"] == "apf-rl"
    rec = ds.episodes[0]
    assert rec.termination_reason == "time_limit"  # the RL tracker keeps the formation with the target
    err = rec.extras["tracking_error_m"]
    assert err.shape == (rec.n_steps, 2) and float(err[60:].mean()) < 0.3  # after the start-up transient
    policy = make_policy("apf-rl")
    assert policy.name == "apf-rl" and type(policy.tracker).__name__ == "RLTracker"


def test_the_rl_tracker_is_for_the_apf_expert_only(tmp_path, capsys):
    assert main(["demos", "--expert", "mpc", "--tracker", "rl", "--out", str(tmp_path / "x")]) == 2
    assert "--tracker rl" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
