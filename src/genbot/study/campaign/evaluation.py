"""The zoo's evaluation protocol for a count plan, evaluations of a policy on many robots side by
side (each cached as it finishes), and the zero-action baseline the zoo keeps beside the students."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from genbot.experts.config import PRESETS
from genbot.experts.protocol import EvalProtocol
from genbot.io import atomic_write_json, read_json
from genbot.resources import Resources, StageResources
from genbot.study.jobs import ZERO_ACTION, EvaluateTask, evaluate_task, read_evaluation, require_done
from genbot.study.layout import StudyLayout
from genbot.study.plan import CountPlan
from genbot.tasks import run_tasks


RECORD = ("mean_return", "std_return", "fall_fraction", "mean_length")
"""What an evaluation keeps of its summary, in the zoo's entries and the report."""


def kept_summary(result) -> dict[str, float]:
    s = result.summary()
    return {k: s[k] for k in RECORD}


def protocol(plan: CountPlan) -> dict[str, Any]:
    return EvalProtocol(num_envs=plan.eval_envs, seed=plan.seed + 1, max_steps=plan.eval_steps).record()


def evaluate_resources(plan: CountPlan, resources: Resources) -> StageResources:
    return resources.evaluate.resolved(PRESETS[plan.expert_preset].backend)


def evaluations(policy: str, robots: list[str], work: StudyLayout, name: str, plan: CountPlan,
                 resources: Resources) -> list[EvaluateTask]:
    """One task per robot for `policy` (a checkpoint, or ZERO_ACTION) under the zoo's protocol, each
    cached at `work.evaluation(name, robot)` as it finishes (a killed evaluation resumes)."""
    res = evaluate_resources(plan, resources)
    return [EvaluateTask(policy, rid, str(work.evaluation(name, rid)), plan.eval_envs, plan.seed + 1, plan.eval_steps, res.backend,
                         res.device, keep=RECORD) for rid in robots]


def evaluate_all(policy: str, robots: list[str], work: StudyLayout, name: str, plan: CountPlan,
                  resources: Resources) -> dict[str, dict[str, float]]:
    """One record per robot for `policy`, the robots evaluated side by side."""
    tasks = evaluations(policy, robots, work, name, plan, resources)
    require_done(run_tasks(evaluate_task, tasks, evaluate_resources(plan, resources),
                           lambda t: {"robot": t.robot, "out": t.out}, work.task_log("evaluate")), "evaluations")
    return {rid: read_evaluation(work.evaluation(name, rid)) for rid in robots}


BASELINE = "baseline.json"


def baseline(plan: CountPlan, root: Path, work: StudyLayout, from_zoo: bool, resources: Resources) -> dict[str, Any] | None:
    """The zero-action (nominal pose) policy on the test robots, kept in the zoo beside the students."""
    path = root / "study" / plan.name / BASELINE
    tests = plan.robot_ids(plan.test)
    if path.is_file():
        data = read_json(path, "study baseline")
        if data.get("protocol") == protocol(plan) and set(tests) <= set(data.get("test", {})):
            return data
    if from_zoo:
        return None
    data = {"policy": "nominal pose (zero action)", "protocol": protocol(plan),
            "test": evaluate_all(ZERO_ACTION, tests, work, "baseline", plan, resources)}
    atomic_write_json(path, data)
    return data
