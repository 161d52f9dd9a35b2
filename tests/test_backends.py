"""The local backend's worker processes end with the experiment that started them."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fisher.experiments.backends import map_runs, worker_pool

pytestmark = pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended while we looked
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_workers_run_module_functions_and_return_every_result():
    assert sorted(map_runs(divmod, [(7, 2), (9, 4), (1, 1)], workers=2)) == [(0, (3, 1)), (1, (2, 1)), (2, (1, 0))]


def _pid_after(seconds: float) -> int:
    time.sleep(seconds)
    return os.getpid()


def test_one_pool_serves_every_call_made_in_its_block():
    # Stage 2's phases share one pool: its two workers start once, not once per phase.
    tasks = [(1.0,), (1.0,)]
    with worker_pool("local", 2) as pool:
        first = {pid for _, pid in map_runs(_pid_after, tasks, workers=2, pool=pool)}
        second = {pid for _, pid in map_runs(_pid_after, tasks, workers=2, pool=pool)}
    assert len(first | second) <= 2 and os.getpid() not in first  # a pool per call: four processes
    assert not any(_alive(pid) for pid in first | second)  # the block's end ends its workers
    for backend, workers in (("local", 1), ("ray", 1)):
        try:
            with worker_pool(backend, workers) as none:
                assert none is None  # one worker runs in this process; Ray schedules its own
        except ValueError as e:  # Ray is an optional extra
            assert "needs Ray" in str(e)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killing_the_experiment_ends_its_workers(sig):
    # SIGTERM and SIGKILL skip the pool's shutdown: without a watch the workers trained on, orphaned.
    script = "import time; from fisher.experiments.backends import map_runs; " \
             "list(map_runs(time.sleep, [(300,), (300,)], workers=2))"
    parent, workers = subprocess.Popen([sys.executable, "-c", script]), []
    try:
        deadline = time.time() + 120
        while len(workers := [c for c in _children(parent.pid) if b"spawn_main" in
                              Path(f"/proc/{c}/cmdline").read_bytes()]) < 2:
            assert time.time() < deadline, "the two workers did not start"
            assert parent.poll() is None
            time.sleep(0.2)
        time.sleep(2.0)  # the initializer (the watch) runs before a worker takes its first task
        assert all(_alive(w) for w in workers)  # asleep in their tasks
        os.kill(parent.pid, sig)
        parent.wait(timeout=30)
        deadline = time.time() + 20
        while any(_alive(w) for w in workers):
            assert time.time() < deadline, f"workers {workers} outlived their experiment"
            time.sleep(0.2)
    finally:  # nothing left behind if the test fails
        if parent.poll() is None:
            parent.kill()
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
