"""The settings an experiment folder was made with (``OUT/experiment.json``).

An interrupted experiment continues where it stopped, so its folder is read back
run by run.  That is only sound if the runs in it were made with the settings
asked for now: a ``--quick`` folder continued as a full one, or a 120-episode one
asked for 200, would report its old runs as the new result.  The folder is
therefore stamped with what decides its contents (the profile and budgets, not
the subset of the grid chosen, which may grow between calls), and a call with
other settings is refused before any work.
"""
from __future__ import annotations

import json
from pathlib import Path

STAMP_FILE = "experiment.json"


def check_folder(out, settings: dict) -> None:
    """ValueError if ``out`` was stamped with settings other than ``settings`` (JSON-ready)."""
    path = Path(out) / STAMP_FILE
    if not path.is_file():
        return
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable experiment stamp ({e})") from None
    wanted = json.loads(json.dumps(settings))
    if stored != wanted:
        diff = [f"{k}: stored {stored.get(k)!r}, asked {wanted.get(k)!r}" for k in sorted(set(stored) | set(wanted))
                if stored.get(k) != wanted.get(k)]
        raise ValueError(f"--out {str(out)!r} holds an experiment of other settings ({'; '.join(diff)}); "
                         "continue it with those, or choose a new folder")


def stamp_folder(out, settings: dict) -> None:
    """Check ``out`` against ``settings`` (:func:`check_folder`), then stamp it with them."""
    from fisher.sim.record import atomic_write
    check_folder(out, settings)
    path = Path(out) / STAMP_FILE
    if not path.is_file():
        with atomic_write(path) as f:
            f.write((json.dumps(settings, indent=2, sort_keys=True) + "\n").encode())
