"""Keep finished offline runs of an experiment folder in a small copy, and put them back.

    python tools/keep_runs.py keep OUT DEST NAME...   # OUT/runs/NAME -> DEST/runs/NAME (+ its evaluations)
    python tools/keep_runs.py restore DEST OUT        # DEST/runs/* -> OUT/runs/*, DEST/evals/* -> OUT/evals/*

An experiment folder (runs/, datasets/, evals/) is not committed: its datasets are ~100 MB, and a
run's checkpoint holds the optimiser's moments (15 MB for a 20,000-step MAIGDT).  What a later
experiment needs of a finished run is its policy file (it drives and starts DAgger iterations, and
evaluations run it), its log rows and the digests of what it was trained on.  A kept run holds
those: config.json, log.csv, curve.png, policy.safetensors and a checkpoint without the learner and
optimiser arrays, marked ``kept`` (fisher.learn.offline.KEPT_KEY), which the offline loop reads back
as finished but refuses to resume or extend.  Each run's evaluations (OUT/evals/*.json whose policy
is that run, with its first episode's record) go along; they carry the policy file's digest, so they stay valid.

The datasets are recorded again by ``fisher reproduce`` in the restored folder: a run checks them
by the content digest its checkpoint keeps (fisher.data.dataset.dataset_digest), so the same
episodes recorded again are its data.  A run whose checkpoint predates that digest is refused here.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from fisher.learn.checkpoint import load_checkpoint, save_checkpoint
from fisher.learn.offline import CHECKPOINT_FILE, CHECKPOINT_KIND, KEPT_KEY, run_finished
from fisher.learn.policy import POLICY_FILE

FILES = ("config.json", "log.csv", "curve.png", POLICY_FILE)
DROPPED = ("learner/", "opt")


def keep(out: Path, dest: Path, names: list[str]) -> None:
    for name in names:  # every run checked before anything is written
        run = out / "runs" / name
        if not run_finished(run):
            raise SystemExit(f"{run}: no finished offline run")
        _, meta = load_checkpoint(run / CHECKPOINT_FILE, CHECKPOINT_KIND)
        if not all("content_sha256" in d for d in meta["datasets"]):
            raise SystemExit(f"{run}: its checkpoint keeps no content digest of its datasets (made before it "
                             "existed): datasets recorded again would not be its data")
    for name in names:
        run, kept = out / "runs" / name, dest / "runs" / name
        arrays, meta = load_checkpoint(run / CHECKPOINT_FILE, CHECKPOINT_KIND)
        kept.mkdir(parents=True, exist_ok=True)
        for f in FILES:
            if (run / f).is_file():
                shutil.copy2(run / f, kept / f)
        small = {k: v for k, v in arrays.items() if not k.startswith(DROPPED)}
        meta = {k: v for k, v in meta.items() if k not in ("format", "format_version")}
        meta[KEPT_KEY] = "learner and optimiser arrays dropped by tools/keep_runs.py"
        save_checkpoint(kept / CHECKPOINT_FILE, small, meta)
        evals = [p for p in (out / "evals").glob("*.json")
                 if json.loads(p.read_text())["spec"]["policy"] == f"offline:{name}"]
        (dest / "evals").mkdir(parents=True, exist_ok=True)
        for p in evals:  # the metrics and the first episode's record (the trajectory figures)
            for f in (p, p.with_name(f"{p.stem}_first.npz")):
                if f.is_file():
                    shutil.copy2(f, dest / "evals" / f.name)
        size = sum(p.stat().st_size for p in kept.iterdir()) / 1e6
        print(f"kept {name}: {size:.1f} MB, {len(evals)} evaluations")


def restore(dest: Path, out: Path) -> None:
    runs = sorted(p for p in (dest / "runs").iterdir() if p.is_dir())
    for kept in runs:
        there = out / "runs" / kept.name
        if there.exists() and any(there.iterdir()):
            raise SystemExit(f"{there} exists and is not empty: move it away to restore the kept run")
    for kept in runs:
        shutil.copytree(kept, out / "runs" / kept.name, dirs_exist_ok=True)
    (out / "evals").mkdir(parents=True, exist_ok=True)
    evals = list((dest / "evals").iterdir()) if (dest / "evals").is_dir() else []
    for p in evals:
        if not (out / "evals" / p.name).exists():
            shutil.copy2(p, out / "evals" / p.name)
    print(f"restored {len(runs)} runs and {sum(p.suffix == '.json' for p in evals)} evaluations into {out}")


def main(argv: list[str]) -> None:
    if len(argv) >= 4 and argv[0] == "keep":
        keep(Path(argv[1]), Path(argv[2]), argv[3:])
    elif len(argv) == 3 and argv[0] == "restore":
        restore(Path(argv[1]), Path(argv[2]))
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
