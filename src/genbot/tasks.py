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
import signal
import socket
import threading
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


STOP_SIGNAL = signal.SIGUSR1
"""What a gracefully stopping local pool sends its workers (`run_tasks(graceful=True)`): a training
expert saves and returns (`genbot.experts.train.deferred_interrupt`), an idle worker starts nothing
more. Not SIGINT or SIGTERM, which an expert counts towards a second, immediate interrupt, and
Ctrl-C in a terminal has reached the workers already."""

_graceful = False
"""This process runs a graceful `run_tasks`' jobs: its parent during the block, or a worker of its pool."""
_stop_requested = False


def stop_requested() -> bool:
    """Whether this process, running a graceful `run_tasks`' jobs, was asked to stop (a signal, or
    STOP_SIGNAL from the pool's parent)."""
    return _stop_requested


def note_stop() -> None:
    """A job's own signal handler (an expert's `deferred_interrupt`) passes its signal on: in a
    graceful `run_tasks`' process the block starts no further job; elsewhere nothing changes."""
    global _stop_requested
    _stop_requested = _stop_requested or _graceful


class Stopped(KeyboardInterrupt):
    """A graceful `run_tasks` stopped by SIGINT or SIGTERM: the jobs that had started and did not
    finish (each saved what it had, if it saves on a stop), for the caller to keep."""

    def __init__(self, jobs: Sequence[Any]) -> None:
        super().__init__(f"stopped with {len(jobs)} job(s) unfinished")
        self.jobs = list(jobs)


_POOL_PARENT: int | None = None
"""In a local pool process, the process that started it (`pool_worker`); None elsewhere."""


def pool_worker(threads: int, graceful: bool = False) -> None:
    """A local pool process's initializer: it dies with its parent and runs on `threads` threads. In
    a graceful pool, STOP_SIGNAL marks a stop as requested (it arrives ignored until then: the
    parent ignores it while it starts the pool, and an ignored signal stays ignored across exec),
    and Ctrl-C is left to the parent, which passes it on as STOP_SIGNAL: a KeyboardInterrupt in an
    idle worker would break the pool, and the pool would then SIGTERM the experts still saving."""
    global _POOL_PARENT, _graceful
    die_with_parent()
    _POOL_PARENT = os.getppid()
    use_threads(threads)
    if graceful:
        _graceful = True
        signal.signal(STOP_SIGNAL, lambda signum, frame: note_stop())
        signal.signal(signal.SIGTERM, _worker_sigterm)
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker_sigterm(signum, frame) -> None:
    """SIGTERM to an idle graceful worker: it exits if its parent died (the die-with-parent signal),
    else it takes it as a stop (a SIGTERM to the whole process group, as Slurm or systemd send,
    must not kill it: the pool would break and SIGTERM the experts still saving)."""
    _exit_if_orphaned()
    note_stop()


def pooled(fn: Callable[[Job], Row], job: Job) -> Row:
    """`guarded(fn, job)` in a local pool process whose parent still lives. A task that takes the
    SIGTERM its parent's death sends as "save and return" (an expert does) leaves its worker alive,
    and the worker would go on to the jobs already queued for it, or wait for more forever: with no
    parent, before a job or after one (a stopped expert ends in KeyboardInterrupt), it exits instead.
    A job that reaches a worker asked to stop does not start (KeyboardInterrupt, as a stopped one)."""
    _exit_if_orphaned()
    if stop_requested():
        raise KeyboardInterrupt
    try:
        return guarded(fn, job)
    finally:
        _exit_if_orphaned()


def _exit_if_orphaned() -> None:
    if os.getppid() != _POOL_PARENT:
        os._exit(1)


def run_tasks(fn: Callable[[Job], Row], jobs: Sequence[Job], res: StageResources, label: Callable[[Job], dict[str, Any]],
              on_done: Callable[[Row], None] = lambda row: None, num_cpus: int | None = None,
              then: Callable[[Job, Row], Sequence[Job]] = lambda job, row: (), graceful: bool = False) -> list[Row]:
    """Every job's row in the order of `jobs`, each with `label(job)` merged in (so a failed row still
    names its robot); `on_done` sees each row as it finishes. `num_cpus` caps a Ray started here.
    `then(job, row)`, asked after `on_done`, gives the jobs that follow a finished one (an expert's
    second chance after a first pass below the gate): here and on a local pool they start as soon
    as a worker is free, ahead of the jobs still queued, so a follow-up never waits for the rest of
    the batch while a core idles (Ray queues them behind the jobs already submitted); their rows
    come after the others', in the order they were given.
    An error in `on_done` or `then` (storing a finished result, say) is raised once every job has
    finished: leaving a pool's block at once would still wait for the running jobs, silently, and
    drop their rows, where going on keeps what they compute.
    `graceful` (this process and a local pool; Ray has its own cancellation): SIGINT or SIGTERM
    starts no further job, tells the running ones to stop (STOP_SIGNAL; an expert saves and returns),
    hands on the rows of those that finish anyway, and raises `Stopped` with the others. A second
    signal raises KeyboardInterrupt here at once; the running jobs, told to stop, still end their
    step, unstored. Without it, SIGTERM ends this process and its workers with it."""
    jobs = list(jobs)
    rows: list[Row | None] = [None] * len(jobs)
    queue = deque(range(len(jobs)))
    errors: list[Exception] = []

    def finish(i: int, row: Row) -> None:
        rows[i] = {**label(jobs[i]), **row}
        try:
            on_done(rows[i])
            follow = [] if stop_requested() else list(then(jobs[i], rows[i]))  # stopping: none would start
        except Exception as e:
            errors.append(e)
            return
        jobs.extend(follow)
        rows.extend([None] * len(follow))
        queue.extendleft(reversed(range(len(jobs) - len(follow), len(jobs))))

    stopped: list[Job] = []
    workers = min(res.workers, len(jobs))
    if res.executor == "ray":
        with ray_session(res, num_cpus):
            _run_ray(fn, jobs, queue, res, finish)
        graceful_stop = False
    elif workers <= 1:
        graceful_stop = _run_here(fn, jobs, queue, finish, graceful, stopped)
    else:
        graceful_stop = _run_pool(fn, jobs, queue, finish, graceful, stopped, workers)
    if graceful_stop:
        raise Stopped(stopped) from (errors[0] if errors else None)
    if errors:
        raise errors[0]
    return [r for r in rows if r is not None]


def _outcome(get: Callable[[], Row], graceful: bool) -> Row | None:
    """A job's row, or None where it stopped on a graceful stop's signal (having saved what it had)."""
    try:
        return get()
    except KeyboardInterrupt:
        if not graceful:
            raise
        return None


def _run_here(fn: Callable[[Job], Row], jobs: list[Job], queue: deque[int], finish: Callable[[int, Row], None],
              graceful: bool, stopped: list[Job]) -> bool:
    """The queue in this process, one job after another; whether a graceful stop ended it."""
    with _stop_on_signal(graceful, {}) as stopping:
        while queue and not stopping():
            i = queue.popleft()
            row = _outcome(lambda: guarded(fn, jobs[i]), graceful)  # an expert takes the signal itself
            if row is None:
                stopped.append(jobs[i])
                break
            finish(i, row)
        return graceful and (stopping() or bool(stopped))


def _run_pool(fn: Callable[[Job], Row], jobs: list[Job], queue: deque[int], finish: Callable[[int, Row], None],
              graceful: bool, stopped: list[Job], workers: int) -> bool:
    """The queue on a local pool of `workers` processes; whether a graceful stop ended it. No more
    jobs in the pool than workers, so a follow-up is next in line, not behind the queue."""
    ignoring = graceful and _main_thread()
    previous = signal.signal(STOP_SIGNAL, signal.SIG_IGN) if ignoring else None
    try:
        # spawn, not fork: a forked child of a process with live torch/Ray/Warp threads can deadlock.
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=pool_worker, initargs=(pool_threads(workers), graceful)) as pool, \
                _stop_on_signal(graceful, pool._processes) as stopping:  # the executor's {pid: process}
            running: dict[Any, int] = {}
            while running or (queue and not stopping()):
                while queue and not stopping() and len(running) < workers:
                    i = queue.popleft()
                    running[pool.submit(pooled, fn, jobs[i])] = i
                done, _ = wait(running, timeout=1.0 if graceful else None, return_when=FIRST_COMPLETED)
                if stopping():  # again each second: a worker still starting ignored the first
                    _signal_all(pool._processes, STOP_SIGNAL)
                for future in sorted(done, key=running.__getitem__):
                    i = running.pop(future)
                    row = _outcome(future.result, graceful)  # None: told to stop, it saved or never started
                    if row is None:
                        stopped.append(jobs[i])
                    else:
                        finish(i, row)
            return graceful and (stopping() or bool(stopped))
    finally:
        if ignoring:
            signal.signal(STOP_SIGNAL, previous)


def _signal_all(workers: dict[int, Any], signum: int) -> None:
    for pid in list(workers):
        try:
            os.kill(pid, signum)
        except ProcessLookupError:  # it has just exited
            pass


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def _stop_on_signal(enabled: bool, workers: dict[int, Any]) -> Iterator[Callable[[], bool]]:
    """For a graceful `run_tasks`: the first SIGINT or SIGTERM sets the stop this block reads and
    sends STOP_SIGNAL to each of `workers` ({pid: process}; none where the jobs run here, whose own
    handlers pass a signal on with `note_stop`); a second raises KeyboardInterrupt at once. Signals
    reach the main thread only: elsewhere, and where not `enabled`, nothing changes. The stop is
    this block's: it is cleared on the way out."""
    global _graceful, _stop_requested
    if not enabled or not _main_thread():
        yield lambda: False
        return
    hits: list[int] = []

    def handler(signum, frame) -> None:
        hits.append(signum)
        if len(hits) > 1:
            raise KeyboardInterrupt
        note_stop()
        _signal_all(workers, STOP_SIGNAL)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    _graceful, _stop_requested = True, False
    try:
        yield stop_requested
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
        _graceful, _stop_requested = False, False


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
