"""A study's stages as tasks that `genbot.tasks.run_tasks` can run in this process, on a local pool
or on a Ray cluster: one collection, one student's distillation, one evaluation each, and one
student start to finish (its distillation, then its evaluations).

A task names its inputs by path or zoo id (never by a loaded object), so it pickles to any worker,
and it is idempotent: a complete output is kept, a partial one resumes (a collection's `.partial`
file, a student's `latest.pt`), and each output is written atomically. A retried task therefore
redoes only what its dead worker had not finished.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from genbot.config import from_dict
from genbot.data.config import CollectConfig
from genbot.distill.config import DistillConfig
from genbot.errors import GenbotError
from genbot.generate.importer import import_robot
from genbot.generate.variants import parse_id
from genbot.io import atomic_write_json, read_json
from genbot.policy.config import LATEST_CHECKPOINT

ZERO_ACTION = ""
"""The policy spec of the zero-action (nominal pose) baseline."""
PROTOCOL_KEY = "protocol"
"""Where an evaluation's JSON keeps the protocol it ran under (`EvaluateTask.protocol`)."""


def _policy(spec: str, device: str, zoo: str | None):
    from genbot.experts.policy import NominalPosePolicy
    from genbot.zoo import load_policy

    return NominalPosePolicy() if spec == ZERO_ACTION else load_policy(spec, device, Path(zoo) if zoo else None)


@dataclass(frozen=True)
class CollectTask:
    expert: str
    """A zoo id or an expert run folder."""
    robot: str
    out: str
    config: CollectConfig
    zoo: str | None = None


def collect_task(task: CollectTask) -> dict[str, Any]:
    from genbot.data.demos import collect

    expert = _policy(task.expert, task.config.device, task.zoo)
    collect(expert, import_robot(task.robot), Path(task.out), task.config, task.robot)
    return {"status": "collected"}


@dataclass(frozen=True)
class DistillTask:
    files: tuple[str, ...]
    out: str
    config: DistillConfig
    device: str = "cpu"
    nproc: int = 1
    """Above 1: one DDP job of this many processes under torchrun (`python -m genbot.study.jobs`)."""


TASK_FILE = "distill_task.json"


def distill_task(task: DistillTask) -> dict[str, Any]:
    out = Path(task.out)
    if (out / "metrics.json").is_file():
        return {"status": "skipped (done)", "best_val_loss": read_json(out / "metrics.json").get("best_val_loss")}
    if task.nproc > 1:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / TASK_FILE, {"files": list(task.files), "out": task.out, "config": asdict(task.config), "device": task.device})
        cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(task.nproc),
               "-m", "genbot.study.jobs", str(out / TASK_FILE)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise GenbotError(f"torchrun ({task.nproc} processes) for {out} exited {run.returncode}: {run.stderr.strip()[-400:]}")
        return {"status": f"distilled (DDP, {task.nproc} processes)", "best_val_loss": read_json(out / "metrics.json")["best_val_loss"]}
    return {"status": "distilled", "best_val_loss": _distill(task)["best_val_loss"]}


def _distill(task: DistillTask) -> dict[str, Any]:
    from genbot.distill.train import distill

    out = Path(task.out)
    return distill([Path(f) for f in task.files], out, task.config, device=task.device, resume=(out / LATEST_CHECKPOINT).exists())


@dataclass(frozen=True)
class EvaluateTask:
    policy: str
    """A zoo id, a checkpoint or run folder, or ZERO_ACTION."""
    robot: str
    out: str
    """The evaluation's JSON: `record` and the evaluation's summary."""
    num_envs: int
    seed: int
    max_steps: int
    backend: str = "cpu"
    device: str = "cpu"
    knee_scale: float | None = None
    """The robot's restricted knees rescaled to this fraction of their range (the OOD curve)."""
    zoo: str | None = None
    record: dict[str, Any] = field(default_factory=dict)
    keep: tuple[str, ...] = ()
    """The summary's fields to write (empty: all of them)."""

    def protocol(self) -> dict[str, Any]:
        """What the measurement is besides the policy file (which a caller's path names): it is
        written with the numbers, and a cached result under another protocol is evaluated again.
        The backend and device are not in it: CPU and GPU physics under one protocol measure the
        same thing."""
        return {"num_envs": self.num_envs, "seed": self.seed, "max_steps": self.max_steps, "knee_scale": self.knee_scale}


def read_evaluation(path: Path) -> dict[str, Any]:
    """An evaluation task's record and summary, without the protocol it was cached under."""
    data = read_json(path, "evaluation")
    data.pop(PROTOCOL_KEY, None)
    return data


def evaluate_task(task: EvaluateTask) -> dict[str, Any]:
    from genbot.generate.robot import restrict_joints
    from genbot.experts.evaluate import evaluate

    out = Path(task.out)
    if out.is_file() and read_json(out, "evaluation").get(PROTOCOL_KEY) == task.protocol():
        return {"status": "skipped (done)"}
    robot = import_robot(task.robot)
    if task.knee_scale is not None:
        robot = restrict_joints(robot, {f"{leg}_knee_joint": task.knee_scale for leg in parse_id(task.robot).joint_limit.legs})
    result = evaluate(_policy(task.policy, task.device, task.zoo), robot, task.robot, num_envs=task.num_envs, backend=task.backend,
                      device=task.device, seed=task.seed, max_steps=task.max_steps)
    summary = result.summary()
    atomic_write_json(out, {**task.record, **{k: v for k, v in summary.items() if not task.keep or k in task.keep},
                            PROTOCOL_KEY: task.protocol()})
    return {"status": "evaluated", "mean_return": result.mean_return}


@dataclass(frozen=True)
class StudentTask:
    """One student start to finish in one worker: its distillation, then its evaluations (of its
    `best.pt`). A pool of these never waits for a batch's slowest student, as a distil-then-evaluate
    barrier per batch did: a C8 student (a fraction of the data) or a resumed one finished early and
    left its core idle while its partner trained for up to 25 min. The evaluations run where their
    student trained, on the worker's threads."""

    distill: DistillTask
    evaluations: tuple[EvaluateTask, ...]


def student_task(task: StudentTask) -> dict[str, Any]:
    status = distill_task(task.distill)["status"]
    evaluated = sum(evaluate_task(e)["status"] == "evaluated" for e in task.evaluations)
    return {"status": f"{status}; {evaluated} of {len(task.evaluations)} evaluations run, the rest kept"}


def require_done(rows: list[dict[str, Any]], what: str) -> None:
    """One error line for a stage whose tasks did not all finish (a rerun resumes the rest)."""
    failed = [r for r in rows if r["status"].startswith("failed")]
    if failed:
        first = failed[0]
        name = first.get("robot") or first.get("out")
        raise GenbotError(f"{len(failed)} of {len(rows)} {what} failed, first {name}: {first['status']} (a rerun resumes)")


if __name__ == "__main__":  # one rank of a DDP student: torchrun -m genbot.study.jobs TASK_FILE

    spec = read_json(Path(sys.argv[1]))
    _distill(DistillTask(tuple(spec["files"]), spec["out"], from_dict(DistillConfig, spec["config"], "distill"), spec["device"]))
