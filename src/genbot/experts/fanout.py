"""Train many experts: one job per robot on a local process pool (default) or a Ray cluster.

Jobs are idempotent (a robot whose run folder is complete is skipped, a partial one resumes),
one failing robot never stops the others, and every call ends with a summary row per robot.
Ray: tasks ask for `gpus_per_task` GPU fractions, failed tasks are retried, and `address`
connects to an existing cluster (`ray.init(address=...)`); without it Ray starts locally.
"""

from __future__ import annotations

import multiprocessing
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from genbot.errors import GenbotError
from genbot.generate.variants import RobotId
from genbot.host import die_with_parent

EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class ExpertJob:
    robot_id: str
    out: str
    preset: str
    iterations: int | None = None
    num_envs: int | None = None
    backend: str = "cpu"
    device: str = "cpu"
    torch_threads: int | None = None
    overrides: dict[str, Any] = field(default_factory=dict)  # ExpertConfig fields


def run_job(job: ExpertJob) -> dict[str, Any]:
    """Train one robot's expert (in a worker); returns a summary row, never raises."""
    import torch

    from genbot.experts.config import expert_config
    from genbot.experts.train import LATEST, train_expert, training_complete
    from genbot.generate.importer import import_robot

    out = Path(job.out)
    start = time.time()
    if training_complete(out):
        return {"robot": job.robot_id, "status": "skipped (done)", "seconds": 0.0, "out": str(out)}
    try:
        if job.torch_threads:  # the physics gets the same share of the cores as torch, not all of them
            torch.set_num_threads(job.torch_threads)
            os.environ["GENBOT_SIM_THREADS"] = str(job.torch_threads)
        cfg = expert_config(job.preset, **{**job.overrides, **({"num_envs": job.num_envs} if job.num_envs else {})})
        metrics = train_expert(
            import_robot(job.robot_id), out, cfg, iterations=job.iterations, backend=job.backend,
            device=job.device, resume=(out / LATEST).exists(), robot_source=job.robot_id,
        )
        return {"robot": job.robot_id, "status": "trained", "seconds": time.time() - start, "out": str(out),
                "final_train_return": metrics["final_train_return"]}
    except Exception as e:  # one robot's failure is reported, not propagated
        return {"robot": job.robot_id, "status": f"failed: {type(e).__name__}: {e}", "seconds": time.time() - start,
                "out": str(out), "traceback": traceback.format_exc(limit=5)}


def run_local(jobs: list[ExpertJob], workers: int, on_done: Callable[[dict], None]) -> list[dict[str, Any]]:
    rows = []
    # spawn, not fork: a forked child of a process with live torch/Ray/Warp threads can deadlock.
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=multiprocessing.get_context("spawn"),
                             initializer=die_with_parent) as pool:
        futures = [pool.submit(run_job, job) for job in jobs]
        for future in as_completed(futures):
            rows.append(future.result())
            on_done(rows[-1])
    return rows


def run_ray(jobs: list[ExpertJob], address: str | None, gpus_per_task: float, cpus_per_task: float,
            retries: int, on_done: Callable[[dict], None], num_cpus: int | None = None) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise GenbotError("--executor ray: Ray is not installed (pip install 'ray')") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=num_cpus if address is None else None, include_dashboard=False,
                 log_to_driver=False, ignore_reinit_error=True)
    task = ray.remote(num_gpus=gpus_per_task, num_cpus=cpus_per_task, max_retries=retries)(run_job)
    pending = {task.remote(job): job for job in jobs}
    rows = []
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                try:
                    rows.append(ray.get(ref))
                except Exception as e:  # the worker process itself died, retries exhausted
                    rows.append({"robot": job.robot_id, "status": f"failed: {e}", "seconds": 0.0, "out": job.out})
                on_done(rows[-1])
    finally:
        if started:
            ray.shutdown()
    return rows


def run_experts(
    robot_ids: list[str], root: Path, preset: str, executor: str = "local", workers: int = 1,
    iterations: int | None = None, num_envs: int | None = None, backend: str | None = None, device: str | None = None,
    address: str | None = None, gpus_per_task: float = 0.0, cpus_per_task: float = 1.0, retries: int = 2,
    on_done: Callable[[dict], None] = lambda row: None, num_cpus: int | None = None,
    overrides: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """`backend`/`device` default to the preset's backend (cuda:0 for warp), checked before any job starts."""
    from genbot.experts.config import PRESETS
    from genbot.host import check_device

    if executor not in EXECUTORS:
        raise GenbotError(f"--executor {executor}: expected one of {', '.join(EXECUTORS)}")
    if preset not in PRESETS:
        raise GenbotError(f"--preset {preset}: expected one of {', '.join(PRESETS)}")
    backend = backend or PRESETS[preset].backend
    device = device or ("cuda:0" if backend == "warp" else "cpu")
    check_device(backend, device)
    threads = 1 if executor == "local" and workers > 1 else None
    jobs = [
        ExpertJob(rid, str(RobotId.parse(rid).folder(root)), preset, iterations, num_envs, backend, device, threads, dict(overrides or {}))
        for rid in robot_ids
    ]
    if executor == "local":
        rows = run_local(jobs, workers, on_done)
    else:
        rows = run_ray(jobs, address, gpus_per_task, cpus_per_task, retries, on_done, num_cpus)
    order = {rid: i for i, rid in enumerate(robot_ids)}
    return sorted(rows, key=lambda r: order[r["robot"]])


