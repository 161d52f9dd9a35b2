"""fisher.experiments.locks: one process at a time per task of a shared experiment folder."""
import json
import multiprocessing as mp
import os
import socket
import time
import warnings

import pytest

from fisher.experiments.locks import lock_path, task_lock


def _hold(target, seconds, ready):
    with task_lock(target, poll_s=0.05):
        ready.set()
        time.sleep(seconds)


def test_a_second_process_waits_for_the_holder_then_gets_the_lock(tmp_path):
    target = tmp_path / "runs" / "a_run"
    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    holder = ctx.Process(target=_hold, args=(str(target), 1.5, ready))
    holder.start()
    try:
        assert ready.wait(60)
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with task_lock(target, poll_s=0.05):
                waited = time.perf_counter() - t0
                assert json.loads(lock_path(target).read_text())["pid"] == os.getpid()
        assert waited > 0.5  # it did not run alongside the holder
        assert any("another process" in str(w.message) for w in caught)
    finally:
        holder.join(30)
    assert not lock_path(target).exists()  # released


def test_a_lock_left_by_a_dead_process_is_taken_over(tmp_path):
    target = tmp_path / "evals" / "x.json"
    target.parent.mkdir()
    dead = mp.get_context("spawn").Process(target=time.sleep, args=(0,))
    dead.start()
    dead.join()
    lock_path(target).write_text(json.dumps({"host": socket.gethostname(), "pid": dead.pid}))
    t0 = time.perf_counter()
    with task_lock(target, poll_s=5.0):
        assert time.perf_counter() - t0 < 2.0  # no waiting on a gone holder
    assert not lock_path(target).exists()


def test_the_lock_is_released_when_the_task_fails_and_is_not_reentrant(tmp_path):
    target = tmp_path / "d.npz"
    with pytest.raises(ZeroDivisionError):
        with task_lock(target):
            1 / 0
    assert not lock_path(target).exists()
    with task_lock(target):
        with pytest.raises(RuntimeError, match="holds the lock already"):
            with task_lock(target):
                pass
