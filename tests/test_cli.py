"""The command line: simulate, scenarios, compare, and its errors."""
import csv
import json

import numpy as np
import pytest

from fisher.cli import main
from fisher.eval.metrics import METRIC_KEYS, metrics
from fisher.sim.record import EpisodeRecord


def test_simulate_writes_record_metrics_and_plots(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "1", "--agents", "3", "--sim", "sim2", "--policy", "pursuit",
                 "--seed", "0", "--out", str(out), "--quiet"]) == 0
    rec = EpisodeRecord.load(out / "record.npz")
    m = json.loads((out / "metrics.json").read_text())
    for k, v in metrics(rec).items():
        assert m[k] == pytest.approx(v) if np.isfinite(v) else m[k] is None
    assert (out / "trajectory.png").stat().st_size > 1000 and (out / "time_series.png").stat().st_size > 1000
    assert rec.n_agents == 3 and rec.controller == "pursuit"
    printed = capsys.readouterr().out
    assert "E(min-distance)" in printed and "Danger time" in printed


def test_simulate_accepts_a_scenario_file(tmp_path):
    f = tmp_path / "mine.json"
    f.write_text(json.dumps({"name": "mine", "target_path": [[0, 0], [60, 0]], "target_speed_mps": 1.0,
                             "obstacles": [{"center": [30, 25], "radius_m": 5}]}))
    assert main(["simulate", "--scenario", str(f), "--agents", "2", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    rec = EpisodeRecord.load(tmp_path / "o" / "record.npz")
    np.testing.assert_allclose(rec.obstacles, [[30, 25, 5]])


def test_compare_writes_the_table(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--scenario", "G1", "--agents", "2", "--controllers", "pursuit", "--episodes", "2",
                 "--seed", "3", "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["controller"] for r in rows] == ["pursuit"]
    assert set(rows[0]) == {"controller"} | set(METRIC_KEYS) | {k + "_std" for k in METRIC_KEYS}
    per = [metrics(EpisodeRecord.load(out / "records" / f"pursuit_seed{s}.npz")) for s in (3, 4)]
    assert float(rows[0]["min_distance_mean"]) == pytest.approx(np.mean([p["min_distance_mean"] for p in per]))
    assert (out / "overlay.png").exists() and (out / "trajectory_pursuit.png").exists()


@pytest.mark.parametrize("argv,message", [
    (["simulate", "--scenario", "9", "--out", "{tmp}/x"], "scenario"),
    (["simulate", "--agents", "1", "--out", "{tmp}/x"], "--agents"),
    (["simulate", "--seed", "-3", "--out", "{tmp}/x"], "--seed"),
    (["simulate", "--out", "{tmp}/missing/deeper"], "parent folder"),
    (["compare", "--controllers", "apf,foo", "--out", "{tmp}/x"], "--controllers"),
    (["simulate", "--scenario", "{tmp}/nope.json", "--out", "{tmp}/x"], "nope.json"),
])
def test_bad_arguments_give_clear_errors(tmp_path, capsys, argv, message):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    assert code not in (0, None)
    captured = capsys.readouterr()
    assert message in captured.err + captured.out + (str(code) if isinstance(code, str) else "")


def test_scenarios_lists_builtins(capsys, tmp_path):
    assert main(["scenarios", "--plot", str(tmp_path / "s.png")]) == 0
    out = capsys.readouterr().out
    for name in ("1", "2", "3", "4", "5", "G1", "G2", "2-cw", "2-ccw"):
        assert f"\n{name:>6}" in "\n" + out
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_demos_writes_a_loadable_dataset(tmp_path, capsys):
    from fisher.data.dataset import load_dataset
    out = tmp_path / "demos"
    assert main(["demos", "--scenario", "1", "--agents", "2", "--episodes", "2", "--seed", "5",
                 "--out", str(out), "--quiet"]) == 0
    ds = load_dataset(out / "demos_1_n2_apf.npz")
    assert ds.metadata["seeds"] == [5, 6] and ds.metadata["expert"] == "apf" and ds.metadata["randomize"]
    assert all(r.termination_reason == "time_limit" for r in ds.episodes)
    assert (out / "demos_1_n2_apf.png").stat().st_size > 1000


def _run(argv):
    try:
        return main(argv)
    except SystemExit as e:  # argparse's own errors
        return e.code


@pytest.mark.parametrize("argv,message", [
    (["simulate", "--seed", str(10 ** 30), "--out", "{tmp}/x"], "--seed"),
    (["simulate", "--scenario", "{tmp}", "--out", "{tmp}/x"], "--scenario"),
    (["simulate", "--policy", "apf:7", "--out", "{tmp}/x"], "takes no argument"),
    (["simulate", "--policy", "mpc", "--sim", "sim1", "--out", "{tmp}/x"], "sim2 only"),
    (["simulate", "--policy", "nope", "--out", "{tmp}/x"], "policy must be one of"),
    (["simulate", "--out", "{tmp}/file.txt"], "not a folder"),
    (["compare", "--controllers", "pursuit,pursuit", "--out", "{tmp}/x"], "more than once"),
    (["demos", "--expert", "pursuit:1", "--out", "{tmp}/x"], "--expert"),
    (["demos", "--action-noise", "1.5", "--out", "{tmp}/x"], "--action-noise must be a number in [0, 1]"),
    (["scenarios", "--plot", "{tmp}"], "folder"),
    (["scenarios", "--plot", "{tmp}/s.jpeg"], ".png"),
])
def test_bad_input_exits_2_and_leaves_nothing(tmp_path, capsys, argv, message):
    (tmp_path / "file.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    assert _run([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no --out folder, no file


def test_scenarios_plot_follows_the_suffix(tmp_path):
    assert main(["scenarios", "--plot", str(tmp_path / "s.pdf")]) == 0
    assert (tmp_path / "s.pdf").read_bytes()[:5] == b"%PDF-"


def test_ctrl_c_is_a_message_and_exit_130(tmp_path, monkeypatch, capsys):
    import fisher.data.rollout as rollout_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(rollout_module, "rollout", interrupted)
    assert main(["simulate", "--out", str(tmp_path / "x"), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
