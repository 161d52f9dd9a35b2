"""One process at a time per task of an experiment folder.

Two ``fisher reproduce`` processes may share an ``OUT`` folder (e.g. one for
table2's SAC+CTDE rows, one for its FISHER rows).  Their tasks are files, and
some are shared (the demonstrations, a source run, a dataset, an expert's
evaluation); two processes writing one of them at once would corrupt it or
clear the other's half-made run folder.  :func:`task_lock` makes the second
process wait for the first, after which it finds the task done and reads it
back.  The lock is a file next to the task's output (``NAME.lock``) holding
the holder's host and process id; a lock left by a process of this host that
is gone is taken over.
"""
from __future__ import annotations

import json
import os
import socket
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

STALE_EMPTY_S = 30.0  # a lock file still empty after this long was left by a crash mid-create


def lock_path(target) -> Path:
    target = Path(target)
    return target.parent / f"{target.name}.lock"


def _alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _holder(lock: Path):
    """The holder's {"host", "pid"}, "empty" for a file still being written, or None if gone/stale."""
    try:
        text = lock.read_text()
        age = time.time() - lock.stat().st_mtime
    except FileNotFoundError:
        return None
    try:
        holder = json.loads(text)
    except ValueError:
        return "empty" if age < STALE_EMPTY_S else None
    if not isinstance(holder, dict):
        return None
    if holder.get("host") == socket.gethostname() and not _alive(holder.get("pid")):
        return None
    return holder


@contextmanager
def task_lock(target, poll_s: float = 5.0):
    """Hold the lock of the task whose output is ``target`` (a file or folder) for the block,
    waiting while another live process holds it.  RuntimeError if this process holds it already."""
    lock = lock_path(target)
    lock.parent.mkdir(parents=True, exist_ok=True)
    me = {"host": socket.gethostname(), "pid": os.getpid()}
    warned = False
    while True:
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _holder(lock)
            if holder is None:  # stale: its process is gone
                try:
                    lock.unlink()
                except FileNotFoundError:
                    pass
                continue
            if holder == me:
                raise RuntimeError(f"{lock}: this process holds the lock already") from None
            if not warned:
                warnings.warn(f"{Path(target).name}: another process ({holder}) is running this task; waiting for it "
                              f"(if none is, delete {lock})", stacklevel=3)
                warned = True
            time.sleep(poll_s)
            continue
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    try:
        yield
    finally:
        try:
            lock.unlink()
        except FileNotFoundError:
            pass
