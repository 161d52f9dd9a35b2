"""tools/keep_runs.py: a kept finished run, restored into a new experiment folder, is read back there
(its datasets recorded again) instead of trained again, and is never resumed."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

from fisher.experiments.stage2 import run_experiment
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.offline import CHECKPOINT_FILE, CHECKPOINT_KIND, KEPT_KEY, train_offline
from fisher.learn.runfiles import file_digest

torch.set_num_threads(1)
TOOL = Path(__file__).resolve().parents[1] / "tools" / "keep_runs.py"


def _tool():
    spec = importlib.util.spec_from_file_location("keep_runs", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _table2(out):
    return run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], shipped_sources=True,
                          dagger=1, dagger_steps=10)


def test_kept_runs_are_read_back_in_a_new_folder_and_not_resumed(tmp_path, capsys):
    """The model and its DAgger iteration, kept from folder a and restored into b: b records its datasets
    and the iteration's episodes again (the restored model drives; the files name b's folders) and reads
    both runs and their evaluations back."""
    tool = _tool()
    first = _table2(tmp_path / "a")
    names = [o.name for o in first["plan"].offline]
    assert len(names) == 2
    tool.keep(tmp_path / "a", tmp_path / "kept", names)
    for name in names:
        kept = tmp_path / "kept" / "runs" / name
        arrays, meta = load_checkpoint(kept / CHECKPOINT_FILE, CHECKPOINT_KIND)
        assert KEPT_KEY in meta and not any(k.startswith(("learner/", "opt")) for k in arrays)
        full = (tmp_path / "a" / "runs" / name / CHECKPOINT_FILE).stat().st_size
        assert (kept / CHECKPOINT_FILE).stat().st_size < 0.2 * full
    # Their evaluations and no other's (the APF's stay behind).
    policies = [json.loads(p.read_text())["spec"]["policy"] for p in (tmp_path / "kept" / "evals").glob("*.json")]
    ours = [e for e in first["plan"].evals if e.policy.removeprefix("offline:") in names]
    assert len(policies) == len(ours) > 0 and set(policies) == {f"offline:{n}" for n in names}
    assert len(list((tmp_path / "kept" / "evals").glob("*_first.npz"))) == len(ours)
    tool.main(["keep", "--without-evaluations", str(tmp_path / "a"), str(tmp_path / "bare"), *names])
    assert sorted(p.name for p in (tmp_path / "bare" / "runs").iterdir()) == sorted(names)
    assert not (tmp_path / "bare" / "evals").exists()

    tool.restore(tmp_path / "kept", tmp_path / "b")
    stamps = {p: p.stat().st_mtime_ns for p in [*(tmp_path / "b" / "runs").rglob("*"),
                                                 *(tmp_path / "b" / "evals").iterdir()]}
    second = _table2(tmp_path / "b")
    # The datasets and the DAgger episodes were recorded again: other files (their recording time differs,
    # the DAgger episodes name the driver's folder in b) ...
    files = [f"{d.name}.npz" for d in first["plan"].datasets] + first["plan"].offline[1].dagger_datasets()
    for f in files:
        assert file_digest(tmp_path / "a" / "datasets" / f) != file_digest(tmp_path / "b" / "datasets" / f)
    # ... and the runs and their evaluations were read back, not made again.
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())
    assert second["offline"] == first["offline"]
    assert second["evals"] == first["evals"]
    assert (tmp_path / "b" / "table2.md").read_text() == (tmp_path / "a" / "table2.md").read_text()

    with pytest.raises(ValueError, match="kept copy"):
        train_offline(None, None, None, tmp_path / "b" / "runs" / names[0], resume=True, progress=False,
                      extend_to=80)
    with pytest.raises(SystemExit, match="exists: move it away"):
        tool.restore(tmp_path / "kept", tmp_path / "b")  # nothing is overwritten
    (tmp_path / "kept" / "runs" / names[1] / CHECKPOINT_FILE).unlink()  # an interrupted keep
    with pytest.raises(SystemExit, match="not a whole kept run"):
        tool.restore(tmp_path / "kept", tmp_path / "c")
    assert not (tmp_path / "c").exists()


def test_keep_refuses_an_unfinished_run_before_writing_anything(tmp_path):
    tool = _tool()
    (tmp_path / "a" / "runs" / "x").mkdir(parents=True)
    with pytest.raises(SystemExit, match="no finished offline run"):
        tool.keep(tmp_path / "a", tmp_path / "kept", ["x"])
    assert not (tmp_path / "kept").exists()
