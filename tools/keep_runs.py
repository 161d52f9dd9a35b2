"""Keep finished offline runs of an experiment folder in a small copy, and put them back.

    python tools/keep_runs.py keep OUT DEST NAME...   # OUT/runs/NAME -> DEST/runs/NAME (+ its evaluations)
    python tools/keep_runs.py keep --without-evaluations OUT DEST NAME...
    python tools/keep_runs.py restore DEST OUT        # DEST/runs/* -> OUT/runs/*, DEST/evals/* -> OUT/evals/*

An experiment folder (runs/, datasets/, evals/) is not committed: its datasets are ~100 MB, and a
run's checkpoint holds the optimiser's moments (15 MB for a 20,000-step MAIGDT).  What a later
experiment needs of a finished run is its policy file (it drives and starts DAgger iterations, and
evaluations run it), its log rows and the digests of what it was trained on.  A kept run holds
those: config.json, log.csv, curve.png, policy.safetensors and a checkpoint without the learner and
optimiser arrays, marked ``kept`` (fisher.learn.offline.KEPT_KEY), which the offline loop reads back
as finished but refuses to resume or extend.  Each run's evaluations (OUT/evals/*.json whose policy
is that run, with its first episode's record) go along; they carry the policy file's digest, so
they stay valid.  An evaluation's first-episode record is 0.7-1.4 MB at N = 4, against a few
minutes to evaluate again: ``--without-evaluations`` keeps the runs alone.

The datasets are recorded again by ``fisher reproduce`` in the restored folder: a run checks them
by the content digest its checkpoint keeps (fisher.data.dataset.dataset_digest), so the same
episodes recorded again are its data.  ``keep`` writes that digest afresh from each dataset file
that is still the one the run was trained on (its file digest says so), so runs whose checkpoint
predates the digest, or holds an older form of it, are kept too; a run whose datasets are gone and
whose checkpoint has no digest is refused.  Every run is checked before anything is written, and a
restored run appears under its name only when whole (copied under a temporary name, then renamed).
"""
from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from fisher.data.dataset import dataset_digest
from fisher.learn.checkpoint import load_checkpoint, save_checkpoint
from fisher.learn.offline import CHECKPOINT_FILE, CHECKPOINT_KIND, KEPT_KEY, run_finished
from fisher.learn.policy import POLICY_FILE
from fisher.learn.runfiles import file_digest

FILES = ("config.json", "log.csv", "curve.png", POLICY_FILE)
DROPPED = ("learner/", "opt")


def _datasets(run: Path, stored: list[dict]) -> list[dict]:
    """The run's dataset entries with their content digests taken from the files where they are
    still the run's (SystemExit where neither the file nor the checkpoint gives one)."""
    out = []
    for d in stored:
        p = Path(d["path"])
        if p.is_file() and file_digest(p) == d["sha256"]:
            out.append(dict(d, content_sha256=dataset_digest(p)))
        elif "content_sha256" in d:
            out.append(d)
        else:
            raise SystemExit(f"{run}: its dataset {p} is gone or changed, and its checkpoint keeps no content "
                             "digest of it: datasets recorded again could not be checked against it")
    return out


def keep(out: Path, dest: Path, names: list[str], evaluations: bool = True) -> None:
    plans = []
    for name in names:  # every run checked before anything is written
        run = out / "runs" / name
        if not run_finished(run) or not (run / POLICY_FILE).is_file():
            raise SystemExit(f"{run}: no finished offline run")
        arrays, meta = load_checkpoint(run / CHECKPOINT_FILE, CHECKPOINT_KIND)
        plans.append((name, arrays, dict(meta, datasets=_datasets(run, meta["datasets"]))))
    for name, arrays, meta in plans:
        run, kept = out / "runs" / name, dest / "runs" / name
        kept.mkdir(parents=True, exist_ok=True)
        for f in FILES:
            if (run / f).is_file():
                shutil.copy2(run / f, kept / f)
        small = {k: v for k, v in arrays.items() if not k.startswith(DROPPED)}
        meta = {k: v for k, v in meta.items() if k not in ("format", "format_version")}
        meta[KEPT_KEY] = "learner and optimiser arrays dropped by tools/keep_runs.py"
        save_checkpoint(kept / CHECKPOINT_FILE, small, meta)  # last: a folder without it is no kept run
        evals = [p for p in (out / "evals").glob("*.json")
                 if evaluations and json.loads(p.read_text())["spec"]["policy"] == f"offline:{name}"]
        if evals:
            (dest / "evals").mkdir(parents=True, exist_ok=True)
        for p in evals:  # the metrics and the first episode's record (the trajectory figures)
            for f in (p, p.with_name(f"{p.stem}_first.npz")):
                if f.is_file():
                    shutil.copy2(f, dest / "evals" / f.name)
        size = sum(p.stat().st_size for p in kept.iterdir()) / 1e6
        print(f"kept {name}: {size:.1f} MB, {len(evals)} evaluations")


def restore(dest: Path, out: Path) -> None:
    if not (dest / "runs").is_dir():
        raise SystemExit(f"{dest / 'runs'}: no kept runs there")
    runs = sorted(p for p in (dest / "runs").iterdir() if p.is_dir())
    for kept in runs:  # every run checked before anything is written
        if not (kept / CHECKPOINT_FILE).is_file() or \
                KEPT_KEY not in load_checkpoint(kept / CHECKPOINT_FILE, CHECKPOINT_KIND)[1] or \
                not (kept / POLICY_FILE).is_file():
            raise SystemExit(f"{kept}: not a whole kept run (no kept checkpoint or no policy file)")
        there = out / "runs" / kept.name
        if there.exists() and (not there.is_dir() or any(there.iterdir())):
            raise SystemExit(f"{there} exists: move it away to restore the kept run")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    for kept in runs:
        there = out / "runs" / kept.name
        tmp = there.with_name(f".{kept.name}.restoring")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(kept, tmp)
        if there.is_dir():
            there.rmdir()  # empty (checked above)
        os.replace(tmp, there)
    (out / "evals").mkdir(parents=True, exist_ok=True)
    files = sorted((dest / "evals").glob("*.json")) if (dest / "evals").is_dir() else []
    for p in files:  # an evaluation with its record, or not at all; one made in OUT since stays
        if (out / "evals" / p.name).exists():
            continue
        first = p.with_name(f"{p.stem}_first.npz")
        if first.is_file():
            shutil.copy2(first, out / "evals" / first.name)
        shutil.copy2(p, out / "evals" / f".{p.name}.tmp")
        os.replace(out / "evals" / f".{p.name}.tmp", out / "evals" / p.name)
    print(f"restored {len(runs)} runs and {len(files)} evaluations into {out}")


def main(argv: list[str]) -> None:
    if len(argv) >= 5 and argv[:2] == ["keep", "--without-evaluations"]:
        keep(Path(argv[2]), Path(argv[3]), argv[4:], evaluations=False)
    elif len(argv) >= 4 and argv[0] == "keep":
        keep(Path(argv[1]), Path(argv[2]), argv[3:])
    elif len(argv) == 3 and argv[0] == "restore":
        restore(Path(argv[1]), Path(argv[2]))
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
