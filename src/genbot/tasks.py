"""Run a stage's independent tasks (an expert, a collection, a student or an evaluation each)
where its `StageResources` say: in this process one after another, on a local process pool, or as
Ray tasks with CPU and GPU requests and retries (issue 27).

A task is a module-level function of one picklable job that returns a summary row. An exception
inside a task becomes a `failed: ...` row: one robot's failure never stops the others, and a
deterministic error is not worth a retry. A worker that dies (a killed process, a lost node) is
run again by Ray up to `retries` times, and the task resumes from what it had written, so tasks
must be idempotent: skip what is complete, resume what is partial.
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import time
import traceback
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Sequence, TypeVar

from genbot.errors import GenbotError
from genbot.host import die_with_parent
from genbot.resources import Resources, StageResources

Job = TypeVar("Job")
Row = dict[str, Any]


def guarded(fn: Callable[[Job], Row], job: Job) -> Row:
    """`fn(job)`, or a failed row with the exception and a short traceback; either way with the
    host and process that ran it, when it started (Unix time) and its seconds (runs in the worker)."""
    start = time.time()
    where = {"host": socket.gethostname(), "pid": os.getpid(), "started": start}
    try:
        row = fn(job)
        return {"seconds": time.time() - start, **row, **where}
    except Exception as e:
        return {"status": f"failed: {type(e).__name__}: {e}", "seconds": time.time() - start,
                "traceback": traceback.format_exc(limit=5), **where}


def pool_threads(workers: int) -> int:
    """Threads for each of `workers` local pool processes: the cores this process may use, split
    evenly, so tasks side by side never oversubscribe them. Two `cpu`-preset experts on one thread
    each made 1.34-1.36x the iterations per hour of one on both cores (benchmarks/side_by_side.py)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)  # no affinity on macOS
    return max(1, cores // workers)


def use_threads(threads: int) -> None:
    """This process's torch, OpenMP and physics threads to `threads`: the variables reach a torch
    imported later and every physics batch built later; a torch already imported is set directly."""
    import sys

    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "GENBOT_SIM_THREADS"):
        os.environ[var] = str(threads)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


_POOL_PARENT: int | None = None
"""In a local pool process, the process that started it (`pool_worker`); None elsewhere."""


def pool_worker(threads: int) -> None:
    """A local pool process's initializer: it dies with its parent and runs on `threads` threads."""
    global _POOL_PARENT
    die_with_parent()
    _POOL_PARENT = os.getppid()
    use_threads(threads)


def pooled(fn: Callable[[Job], Row], job: Job) -> Row:
    """`guarded(fn, job)` in a local pool process whose parent still lives. A task that takes the
    SIGTERM its parent's death sends as "save and return" (an expert does) leaves its worker alive,
    and the worker would go on to the jobs already queued for it, or wait for more forever: with no
    parent, before a job or after one (a stopped expert ends in KeyboardInterrupt), it exits instead."""
    _exit_if_orphaned()
    try:
        return guarded(fn, job)
    finally:
        _exit_if_orphaned()


def _exit_if_orphaned() -> None:
    if os.getppid() != _POOL_PARENT:
        os._exit(1)


def run_tasks(fn: Callable[[Job], Row], jobs: Sequence[Job], res: StageResources, label: Callable[[Job], dict[str, Any]],
              on_done: Callable[[Row], None] = lambda row: None, num_cpus: int | None = None,
              then: Callable[[Job, Row], Sequence[Job]] = lambda job, row: ()) -> list[Row]:
    """Every job's row in the order of `jobs`, each with `label(job)` merged in (so a failed row still
    names its robot); `on_done` sees each row as it finishes. `num_cpus` caps a Ray started here.
    `then(job, row)`, asked after `on_done`, gives the jobs that follow a finished one (an expert's
    second chance after a first pass below the gate): they start as soon as a worker is free, ahead
    of the jobs still queued, so a follow-up never waits for the rest of the batch while a core
    idles; their rows come after the others', in the order they were given.
    An error in `on_done` or `then` (storing a finished result, say) is raised once every job has
    finished: leaving a pool's block at once would still wait for the running jobs, silently, and
    drop their rows, where going on keeps what they compute."""
    jobs = list(jobs)
    rows: list[Row | None] = [None] * len(jobs)
    queue = deque(range(len(jobs)))
    errors: list[Exception] = []

    def finish(i: int, row: Row) -> None:
        rows[i] = {**label(jobs[i]), **row}
        try:
            on_done(rows[i])
            follow = list(then(jobs[i], rows[i]))
        except Exception as e:
            errors.append(e)
            return
        jobs.extend(follow)
        rows.extend([None] * len(follow))
        queue.extendleft(reversed(range(len(jobs) - len(follow), len(jobs))))

    workers = min(res.workers, len(jobs))
    if res.executor == "ray":
        with ray_session(res, num_cpus):
            _run_ray(fn, jobs, queue, res, finish)
    elif workers <= 1:
        while queue:
            i = queue.popleft()
            finish(i, guarded(fn, jobs[i]))
    else:
        # spawn, not fork: a forked child of a process with live torch/Ray/Warp threads can deadlock.
        # No more jobs in the pool than workers, so a follow-up is next in line, not behind the queue.
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=pool_worker, initargs=(pool_threads(workers),)) as pool:
            running: dict[Any, int] = {}
            while queue or running:
                while queue and len(running) < workers:
                    i = queue.popleft()
                    running[pool.submit(pooled, fn, jobs[i])] = i
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    finish(running.pop(future), future.result())
    if errors:
        raise errors[0]
    return [r for r in rows if r is not None]


@contextmanager
def study_session(resources: Resources, default_backend: str, where: str, num_cpus: int | None = None) -> Iterator[None]:
    """A study's resources checked (`where` names them in an error), then one Ray session for all of
    its stages that run on Ray, none where no stage does."""
    resources.check(default_backend, where)
    ray = resources.ray_stage()
    if ray is None:
        yield
        return
    with ray_session(ray, num_cpus):
        yield


@contextmanager
def ray_session(res: StageResources, num_cpus: int | None = None) -> Iterator[None]:
    """Ray connected (to `res.address`, else started on this machine) for the block, and the GPUs a
    task asks for checked against the cluster's before anything is submitted. A session already open
    (a study's, around all its stages) is reused and left open."""
    try:
        import ray
    except ImportError:
        raise GenbotError("--executor ray: Ray is not installed (pip install 'ray')") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=res.address, num_cpus=num_cpus if res.address is None else None, include_dashboard=False,
                 log_to_driver=False, ignore_reinit_error=True)
    try:
        gpus = ray.cluster_resources().get("GPU", 0.0)
        if res.gpus > gpus:
            raise GenbotError(f"gpus {res.gpus:g} per task: the Ray cluster has {gpus:g} GPU(s)")
        if res.gpus > 1 and res.gpus != int(res.gpus):
            raise GenbotError(f"gpus {res.gpus:g} per task: above 1, Ray takes whole GPUs")
        yield
    finally:
        if started:
            ray.shutdown()


def _ray_guarded(fn: Callable[[Job], Row], job: Job, threads: int) -> Row:
    """`guarded` in a Ray worker on as many threads as the task asked CPUs (a node's tasks side by
    side never oversubscribe its cores)."""
    use_threads(threads)
    return guarded(fn, job)


def _run_ray(fn: Callable[[Job], Row], jobs: list[Job], queue: deque[int], res: StageResources,
             finish: Callable[[int, Row], None]) -> None:
    """Every queued job as a Ray task at once (the cluster schedules them), and each follow-up that
    `finish` queues as soon as it is given."""
    import ray

    task = ray.remote(num_gpus=res.gpus, num_cpus=res.cpus, max_retries=res.retries)(_ray_guarded)
    pending: dict[Any, int] = {}
    while queue or pending:
        while queue:
            i = queue.popleft()
            pending[task.remote(fn, jobs[i], max(1, int(res.cpus)))] = i
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            i = pending.pop(ref)
            try:
                row = ray.get(ref)
            except Exception as e:  # the worker itself died and its retries are spent
                row = {"status": f"failed: {type(e).__name__}: {e}", "seconds": 0.0}
            finish(i, row)
