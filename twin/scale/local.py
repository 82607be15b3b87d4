"""The local engine: jobs in this process (one worker) or in a pool of spawned processes."""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from twin.scale.jobs import Job, JobDone, Ran, done, execute, lost

log = logging.getLogger(__name__)

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def run_local(jobs: Sequence[Job[Any]], workers: int, on_done: Callable[[JobDone[Any]], None],
              max_retries: int = 3) -> None:
    """Run ``jobs`` here (``workers`` <= 1) or in ``workers`` spawned processes.

    A worker that dies (killed, out of memory) breaks the whole pool: the pool is rebuilt and
    every job that had not reported is run again, at most ``max_retries`` more times each.
    """
    if workers <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            on_done(done(i, job, execute(job.fn, job.arg)))
        return
    attempts = dict.fromkeys(range(len(jobs)), 0)
    todo = list(range(len(jobs)))
    while todo:
        todo = _pool_pass(jobs, todo, min(workers, len(todo)), on_done)
        for i in todo:
            attempts[i] += 1
        for i in [i for i in todo if attempts[i] > max_retries]:
            on_done(lost(i, jobs[i], f"WorkerDied: its worker process died {attempts[i]} times"))
        todo = [i for i in todo if attempts[i] <= max_retries]
        if todo:
            log.warning("a worker process died: running %d unfinished job(s) again", len(todo))


@contextmanager
def _one_thread_children() -> Iterator[None]:
    """Workers started inside use one BLAS/OpenMP thread each, as Ray's do.

    So both engines run a job under the same thread settings, and N workers do not start N
    thread pools of one thread per core. Measured on 2 cores (120-pick sweep, 2 workers):
    123 s with one thread, 129 s with two, about the noise between runs; the first run of that
    sweep (217 s) had shared the machine with other work. The variables must be in the
    environment the worker starts with (numpy reads them when it loads), so they are set here,
    in this process, only while the pool starts its workers. A variable already set is kept.
    Results do not depend on it (the rows equal the in-process run's).
    """
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _pool_pass(jobs: Sequence[Job[Any]], todo: list[int], workers: int,
               on_done: Callable[[JobDone[Any]], None]) -> list[int]:
    """Run ``todo`` in one pool; the indices that did not finish because the pool broke."""
    ctx = mp.get_context("spawn")  # fresh interpreters: no inherited GL or MuJoCo state
    pool = ProcessPoolExecutor(workers, mp_context=ctx)
    with _one_thread_children():  # the pool starts its processes on these submits
        pending: dict[Future[Ran], int] = {pool.submit(execute, jobs[i].fn, jobs[i].arg): i
                                           for i in todo}
    broken: list[int] = []
    try:
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                i = pending.pop(f)
                try:
                    ran = f.result()
                except BrokenProcessPool:
                    broken.append(i)
                    continue
                on_done(done(i, jobs[i], ran))
    finally:  # on Ctrl-C the workers got the same SIGINT; do not wait for queued jobs
        pool.shutdown(wait=not broken and not pending, cancel_futures=True)
    return sorted(broken)
