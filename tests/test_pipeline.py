"""fisher pipeline --quick: every stage's output, a finished stage is not redone, an interrupted one resumes."""
import csv

import pytest

import fisher.learn.offline as offline_module
import fisher.learn.train as train_module
from fisher.cli import main
from fisher.data.dataset import load_dataset
from fisher.experiments.pipeline import PipelineConfig, run_pipeline
from fisher.learn.checkpoint import load_checkpoint
from resume_check import assert_same_arrays, interrupted_then_resumed

QUICK = PipelineConfig(quick=True)


def _table(out):
    with open(out / "metrics.csv") as f:
        return {r["controller"]: r for r in csv.DictReader(f)}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One uninterrupted quick pipeline, through the command line."""
    out = tmp_path_factory.mktemp("pipeline") / "run"
    assert main(["pipeline", "--quick", "--out", str(out), "--quiet"]) == 0
    return out


def test_quick_pipeline_end_to_end_and_stage_by_stage_resume(finished):
    out = finished
    demos, offline = load_dataset(out / "demos.npz"), load_dataset(out / "offline.npz")
    assert demos.metadata["expert"] == "apf" and demos.metadata["n_episodes"] == 2
    assert offline.metadata["expert"] == f"madac:{out / 'madac'}" and offline.metadata["n_episodes"] == 2
    table = _table(out)
    assert list(table) == ["APF", "MPC", "MADAC", "FISHER (MAIGDT)"]
    assert all(float(r["min_distance_mean"]) > 0 for r in table.values())
    stamps = {p: p.stat().st_mtime_ns for p in [out / "madac" / "checkpoint.safetensors",
                                                out / "maigdt" / "checkpoint.safetensors",
                                                out / "demos.npz", out / "offline.npz"]}
    (out / "metrics.csv").unlink()  # as if interrupted during the evaluation
    assert main(["pipeline", "--quick", "--out", str(out), "--quiet"]) == 0
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # nothing before the evaluation was redone
    again = _table(out)
    # The same seeds, the same numbers (MPC aside: its real-time deadline makes it depend on machine load).
    for name in ("APF", "MADAC", "FISHER (MAIGDT)"):
        assert again[name] == table[name], name
    # A finished pipeline reads its metrics back: nothing is rewritten, the table is the file's.
    written = (out / "metrics.csv").stat().st_mtime_ns
    rows = run_pipeline(QUICK, out, progress=False)
    assert (out / "metrics.csv").stat().st_mtime_ns == written
    assert {k: {m: repr(v) for m, v in r.items()} for k, r in rows.items()} == {
        k: {m: v for m, v in r.items() if m != "controller"} for k, r in again.items()}


def _record_saves(monkeypatch, module, counter):
    """From now on, the ``counter`` of every checkpoint ``module`` writes, in order."""
    real_save, seen = module.save_checkpoint, []

    def save(path, arrays, meta):
        seen.append(meta["counters"][counter])
        return real_save(path, arrays, meta)

    monkeypatch.setattr(module, "save_checkpoint", save)
    return seen


def test_interrupted_training_stages_resume_to_the_uninterrupted_result(finished, tmp_path, monkeypatch):
    cut = tmp_path / "cut"

    def madac_stopped_part_way():
        _, meta = load_checkpoint(cut / "madac" / "checkpoint.safetensors", "training")
        assert 0 < meta["counters"]["episodes"] < QUICK.madac_episodes
        assert (cut / "demos.npz").is_file() and not (cut / "offline.npz").exists()

    # Ctrl-C right after MADAC's first checkpoint; the next call goes on from it ...
    interrupted_then_resumed(monkeypatch, train_module, lambda: run_pipeline(QUICK, cut, progress=False),
                             lambda: None, at_cut=madac_stopped_part_way)
    demos_written = (cut / "demos.npz").stat().st_mtime_ns
    _, meta = load_checkpoint(cut / "madac" / "checkpoint.safetensors", "training")
    madac_cut_at = meta["counters"]["episodes"]
    madac_saves = _record_saves(monkeypatch, train_module, "episodes")
    cut_at, maigdt_saves = {}, []

    def maigdt_stopped_part_way():
        _, meta = load_checkpoint(cut / "maigdt" / "checkpoint.safetensors", "offline-training")
        cut_at["steps"] = meta["counters"]["steps"]
        assert 0 < cut_at["steps"] < QUICK.maigdt_steps
        assert (cut / "offline.npz").is_file() and not (cut / "metrics.csv").exists()

    def run_to_the_end():
        seen = _record_saves(monkeypatch, offline_module, "steps")
        run_pipeline(QUICK, cut, progress=False)
        maigdt_saves.extend(seen)

    # ... and is cut again right after MAIGDT's first checkpoint, then run to the end.
    interrupted_then_resumed(monkeypatch, offline_module, lambda: run_pipeline(QUICK, cut, progress=False),
                             run_to_the_end, at_cut=maigdt_stopped_part_way)
    assert (cut / "demos.npz").stat().st_mtime_ns == demos_written  # the finished stage was not redone
    # Each training stage went on from its checkpoint: no checkpoint of the resumed calls is at or before the cut.
    assert madac_saves and min(madac_saves) > madac_cut_at
    assert maigdt_saves and min(maigdt_saves) > cut_at["steps"]
    for stage, kind in (("madac", "policy"), ("maigdt", "maigdt")):
        a, _ = load_checkpoint(finished / stage / "policy.safetensors", kind)
        b, _ = load_checkpoint(cut / stage / "policy.safetensors", kind)
        assert_same_arrays(a, b)
    full, resumed = _table(finished), _table(cut)
    for name in ("APF", "MADAC", "FISHER (MAIGDT)"):  # MPC: its real-time deadline depends on the load
        assert resumed[name] == full[name], name


def test_pipeline_refuses_a_scenario_without_demonstrations(tmp_path, capsys):
    assert main(["pipeline", "--scenario", "G1", "--out", str(tmp_path / "x")]) == 2
    assert "demonstration scenario" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
