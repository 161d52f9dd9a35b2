"""fisher pipeline --quick: every stage's output, and a finished stage is not redone."""
import csv

from fisher.cli import main
from fisher.data.dataset import load_dataset


def test_quick_pipeline_end_to_end_and_stage_by_stage_resume(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["pipeline", "--quick", "--out", str(out), "--quiet"]) == 0
    demos, offline = load_dataset(out / "demos.npz"), load_dataset(out / "offline.npz")
    assert demos.metadata["expert"] == "apf" and demos.metadata["n_episodes"] == 2
    assert offline.metadata["expert"] == f"madac:{out / 'madac'}" and offline.metadata["n_episodes"] == 2
    with open(out / "metrics.csv") as f:
        table = {r["controller"]: r for r in csv.DictReader(f)}
    assert list(table) == ["APF", "MPC", "MADAC", "FISHER (MAIGDT)"]
    assert all(float(r["min_distance_mean"]) > 0 for r in table.values())
    stamps = {p: p.stat().st_mtime_ns for p in [out / "madac" / "checkpoint.safetensors",
                                                out / "maigdt" / "checkpoint.safetensors",
                                                out / "demos.npz", out / "offline.npz"]}
    (out / "metrics.csv").unlink()  # as if interrupted during the evaluation
    assert main(["pipeline", "--quick", "--out", str(out), "--quiet"]) == 0
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # nothing before the evaluation was redone
    with open(out / "metrics.csv") as f:
        again = {r["controller"]: r for r in csv.DictReader(f)}
    # The same seeds, the same numbers (MPC aside: its real-time deadline makes it depend on machine load).
    for name in ("APF", "MADAC", "FISHER (MAIGDT)"):
        assert again[name] == table[name], name
    # A finished pipeline reads its metrics back: nothing is rewritten, the table is the file's.
    written = (out / "metrics.csv").stat().st_mtime_ns
    from fisher.experiments.pipeline import PipelineConfig, run_pipeline
    rows = run_pipeline(PipelineConfig(quick=True), out, progress=False)
    assert (out / "metrics.csv").stat().st_mtime_ns == written
    assert {k: {m: repr(v) for m, v in r.items()} for k, r in rows.items()} == {
        k: {m: v for m, v in r.items() if m != "controller"} for k, r in again.items()}


def test_pipeline_refuses_a_scenario_without_demonstrations(tmp_path, capsys):
    assert main(["pipeline", "--scenario", "G1", "--out", str(tmp_path / "x")]) == 2
    assert "demonstration scenario" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
