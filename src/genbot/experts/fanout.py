"""Train many experts: one task per robot, run where the stage's `StageResources` say (this
process, a local process pool or a Ray cluster: `genbot.tasks`).

Tasks are idempotent (a robot whose run folder is complete is skipped, a partial one resumes from
its last checkpoint, also when Ray retries a task whose worker died), one failing robot never stops
the others, and every call ends with a summary row per robot.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping

from genbot.errors import GenbotError
from genbot.experts.config import PRESETS, expert_config
from genbot.generate.importer import import_robot
from genbot.generate.variants import RobotId
from genbot.resources import StageResources
from genbot.tasks import run_tasks


@dataclass(frozen=True)
class ExpertJob:
    robot_id: str
    out: str
    preset: str
    iterations: int | None = None
    num_envs: int | None = None
    backend: str = "cpu"
    device: str = "cpu"
    overrides: dict[str, Any] = field(default_factory=dict)  # ExpertConfig fields


def run_job(job: ExpertJob) -> dict[str, Any]:
    """Train one robot's expert (in a worker); returns its summary row."""
    from genbot.experts.train import LATEST, train_expert, training_complete

    out = Path(job.out)
    start = time.time()
    if training_complete(out, job.iterations):
        return {"status": "skipped (done)", "seconds": 0.0}
    cfg = expert_config(job.preset, **{**job.overrides, **({"num_envs": job.num_envs} if job.num_envs else {})})
    metrics = train_expert(
        import_robot(job.robot_id), out, cfg, iterations=job.iterations, backend=job.backend,
        device=job.device, resume=(out / LATEST).exists(), robot_source=job.robot_id,
    )
    return {"status": "trained", "seconds": time.time() - start, "final_train_return": metrics["final_train_return"]}


def run_experts(
    robot_ids: list[str], root: Path, preset: str, resources: StageResources = StageResources(),
    iterations: int | Mapping[str, int] | None = None, num_envs: int | None = None,
    on_done: Callable[[dict], None] = lambda row: None, num_cpus: int | None = None, overrides: dict[str, Any] | None = None,
    extend: Callable[[dict], int | None] = lambda row: None, graceful: bool = False,
) -> list[dict[str, Any]]:
    """One row per robot, in `robot_ids` order, then one per extension. `iterations` is one budget
    for all, or one per robot (robots on different budgets still share the pool, side by side).
    `extend(row)`, asked after `on_done`, gives a finished robot a further budget (its run resumes
    to it, next in the pool) or None. The backend defaults to the preset's (and the device to cuda:0
    for warp), checked before any task starts; `num_cpus` caps a Ray started here. `graceful`: a
    SIGINT or SIGTERM stops the experts after their current iteration, saved, and raises
    `genbot.tasks.Stopped` with their jobs (`run_tasks`)."""
    if preset not in PRESETS:
        raise GenbotError(f"--preset {preset}: expected one of {', '.join(PRESETS)}")
    res = resources.resolved(PRESETS[preset].backend)
    res.check("experts")
    budget = iterations.get if isinstance(iterations, Mapping) else lambda rid: iterations
    jobs = [
        ExpertJob(rid, str(RobotId.parse(rid).folder(root)), preset, budget(rid), num_envs, res.backend, res.device,
                  dict(overrides or {}))
        for rid in robot_ids
    ]

    def extended(job: ExpertJob, row: dict[str, Any]) -> list[ExpertJob]:
        more = extend(row)
        return [] if more is None else [replace(job, iterations=more)]

    return run_tasks(run_job, jobs, res, lambda job: {"robot": job.robot_id, "out": job.out}, on_done, num_cpus, extended,
                     graceful)
