"""Where the independent runs of an experiment execute: this process, local worker processes, or Ray.

``map_runs(fn, tasks, backend, workers, address)`` calls ``fn(*task)`` for every
task and yields ``(index, result)`` as each finishes (in any order).  An
experiment of several phases (stage 2: source runs, datasets, offline runs,
evaluations) opens :func:`worker_pool` once and passes it to each call, so its
workers start (import torch and CasADi, compile the simulator) once.  ``fn``
must be a module-level function (it is pickled by name for the worker
processes and for Ray).  No scheduling of our own: the local backend is
:class:`concurrent.futures.ProcessPoolExecutor` (spawned processes, so that
no torch or numba state is forked), the Ray backend one ``ray.remote`` task
per run (Ray is an optional extra: ``pip install -e ".[ray]"``).
"""
from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from concurrent.futures import ProcessPoolExecutor, as_completed

BACKENDS = ("local", "ray")


def check_backend(backend: str, workers: int, address: str | None) -> None:
    """ValueError naming the parameter unless the backend can be used as asked."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 256:
        raise ValueError(f"workers must be an integer in 1..256, got {workers!r}")
    if backend == "local" and address is not None:
        raise ValueError("address is for the ray backend (a Ray cluster's address); the local backend takes none")
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("the ray backend needs Ray: pip install -e \".[ray]\" (or pip install 'ray>=2')") from None


def map_runs(fn: Callable, tasks: Sequence[tuple], backend: str = "local", workers: int = 1,
             address: str | None = None, pool: ProcessPoolExecutor | None = None) -> Iterator[tuple[int, object]]:
    """Yield (task index, fn(*task)) as runs finish.  ``workers``: local processes (1: in this process);
    Ray decides its own parallelism from the cluster's CPUs (one CPU per task).  ``pool``: the local
    workers of :func:`worker_pool` to run on (None: a pool for this call alone)."""
    check_backend(backend, workers, address)
    if backend == "ray":
        yield from _ray(fn, tasks, address)
    elif workers == 1:
        for k, task in enumerate(tasks):
            yield k, fn(*task)
    elif pool is not None:
        yield from _submit(pool, fn, tasks)
    else:
        with _local_pool(min(workers, max(len(tasks), 1))) as own:
            yield from _submit(own, fn, tasks)


@contextmanager
def worker_pool(backend: str = "local", workers: int = 1, address: str | None = None):
    """The local worker processes for several :func:`map_runs` calls (``pool=``); None where those
    calls need none (one worker, or Ray).  The workers end when the block does."""
    check_backend(backend, workers, address)
    if backend != "local" or workers == 1:
        yield None
        return
    with _local_pool(workers) as pool:
        yield pool


def _local_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),))


def _submit(pool: ProcessPoolExecutor, fn: Callable, tasks: Sequence[tuple]) -> Iterator[tuple[int, object]]:
    futures = {pool.submit(fn, *task): k for k, task in enumerate(tasks)}
    for f in as_completed(futures):
        yield futures[f], f.result()


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker within a second of its experiment's process going (killed
    with SIGTERM or SIGKILL, which skip the pool's shutdown), instead of training on unwatched and
    holding its run's lock. The run keeps its last checkpoint: checkpoints are written atomically."""
    def watch():
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _ray(fn: Callable, tasks: Sequence[tuple], address: str | None) -> Iterator[tuple[int, object]]:
    import ray
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(fn)
        pending = {remote.remote(*task): k for k, task in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()
