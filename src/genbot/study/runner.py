"""Run a scaling-study plan end to end, resumably: experts -> demonstrations -> students ->
evaluations -> points, power-law fits, the Fig. 4 figure and a Markdown report.

Everything lands under one folder; each artefact is written atomically and reused when present
(experts: complete run folders; demonstrations: validated files; students: `metrics.json`;
evaluations: one JSON each), so a killed study redoes nothing that finished.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from genbot.data.config import CollectConfig
from genbot.distill.config import DistillConfig
from genbot.experts.config import PRESETS
from genbot.experts.fanout import run_experts
from genbot.generate.tables import CLASSES
from genbot.generate.variants import parse_id
from genbot.io import atomic_write_json
from genbot.policy.config import BEST_CHECKPOINT, URMA_PRESETS
from genbot.resources import Resources
from genbot.study.jobs import (CollectTask, DistillTask, EvaluateTask, collect_task, distill_task, evaluate_task, read_evaluation,
                               require_done)
from genbot.study.layout import StudyLayout, slug
from genbot.study.plan import Plan
from genbot.study.report import write_outputs
from genbot.tasks import run_tasks, study_session


@dataclass(frozen=True)
class Student:
    name: str
    robots: tuple[str, ...]
    data_fraction: float = 1.0


@dataclass(frozen=True)
class EvalJob:
    curve: str
    student: Student
    robot: str
    knee_scale: float | None = None  # OOD: restricted knees rescaled to this fraction

    @property
    def key(self) -> str:
        suffix = "" if self.knee_scale is None else f"__knee{self.knee_scale:g}"
        return f"{self.student.name}__{slug(self.robot)}{suffix}"


def students(plan: Plan) -> dict[str, Student]:
    out: dict[str, Student] = {}
    for c in CLASSES:
        for f in plan.fractions:
            out[f"{c}@{f:g}"] = Student(f"{c}@{f:g}", tuple(plan.subset(c, f)))
    for f in plan.fractions:
        out[f"all@{f:g}"] = Student(f"all@{f:g}", tuple(r for c in CLASSES for r in plan.subset(c, f)))
    smallest = out[f"all@{min(plan.fractions):g}"]
    for df in plan.data_fractions:
        # All the data of the smallest subset is exactly the smallest all-class student.
        out[f"data@{df:g}"] = smallest if df == 1.0 else Student(f"data@{df:g}", smallest.robots, df)
    return out


def eval_jobs(plan: Plan, pool: dict[str, Student]) -> list[EvalJob]:
    all_tests = [t for c in CLASSES for t in plan.tests(c)]
    jobs: list[EvalJob] = []
    for k, c in enumerate(CLASSES):
        for f in plan.fractions:
            student = pool[f"{c}@{f:g}"]
            if f"C{k + 1}" in plan.curves:
                jobs += [EvalJob(f"C{k + 1}", student, t) for t in plan.tests(c)]
            if f"C{k + 5}" in plan.curves:
                jobs += [EvalJob(f"C{k + 5}", student, t) for t in all_tests]
    if "C4" in plan.curves:
        jobs += [EvalJob("C4", pool[f"all@{f:g}"], t) for f in plan.fractions for t in all_tests]
    if "C8" in plan.curves:
        jobs += [EvalJob("C8", pool[f"data@{df:g}"], t) for df in plan.data_fractions for t in all_tests]
    if "OOD" in plan.curves:
        for c in CLASSES:
            best = pool[f"{c}@{max(plan.fractions):g}"]
            for t in plan.tests(c):
                if parse_id(t).joint_limit.legs:
                    jobs += [EvalJob("OOD", best, t, s) for s in plan.ood_scales]
    return jobs


def run_study(plan: Plan, out: Path, resources: Resources | None = None, log: Callable[[str], None] = print,
              num_cpus: int | None = None) -> dict:
    """`resources` (default: the plan's) say where each stage runs; they are checked before stage 1,
    and one Ray session serves every stage that uses Ray. `num_cpus` caps a Ray started here."""
    resources = resources or plan.resources
    with study_session(resources, PRESETS[plan.expert_preset].backend, f"plan {plan.name}: resources", num_cpus):
        return _stages(plan, out, resources, log)


def _stages(plan: Plan, out: Path, resources: Resources, log: Callable[[str], None]) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "plan.json", plan.to_dict())
    work = StudyLayout(out)
    pool = students(plan)
    train_robots = sorted({r for s in pool.values() for r in s.robots})
    log(f"stage 1/4: experts for {len(train_robots)} training robots")
    rows = run_experts(train_robots, work.experts, plan.expert_preset, resources.experts,
                       iterations=plan.expert_iterations, num_envs=plan.expert_envs, on_done=work.task_log("experts"))
    failed = [r for r in rows if r["status"].startswith("failed")]
    if failed:
        log(f"  {len(failed)} experts failed; their robots are left out: {', '.join(r['robot'] for r in failed)}")
    ok = sorted(r["robot"] for r in rows if not r["status"].startswith("failed"))

    log("stage 2/4: demonstrations")
    res = resources.collect.resolved(PRESETS[plan.expert_preset].backend)
    cfg = CollectConfig(steps=plan.collect_steps, num_envs=plan.collect_envs, seed=plan.seed, backend=res.backend, device=res.device)
    tasks = [CollectTask(str(work.expert(rid)), rid, str(work.demo(rid)), cfg) for rid in ok]
    require_done(run_tasks(collect_task, tasks, res, lambda t: {"robot": t.robot}, work.task_log("collect")), "collections")
    files = {rid: str(work.demo(rid)) for rid in ok}

    unique = {s.name: s for s in pool.values()}
    log(f"stage 3/4: {len(unique)} students")
    model = URMA_PRESETS["tiny" if plan.small_model else "paper"]
    res = resources.distill.resolved()
    tasks = [DistillTask(tuple(files[r] for r in student.robots if r in files), str(work.student(name)),
                         DistillConfig(epochs=plan.distill_epochs, buffer_slices=plan.distill_buffer_slices, repeat=plan.distill_repeat,
                                       env_fraction=student.data_fraction, seed=plan.seed, model=model), res.device, res.nproc)
             for name, student in unique.items()]
    rows = run_tasks(distill_task, tasks, res, lambda t: {"out": t.out}, work.task_log("distill"))
    require_done(rows, "students")

    jobs = eval_jobs(plan, pool)
    log(f"stage 4/4: {len(jobs)} evaluations")
    res = resources.evaluate.resolved(PRESETS[plan.expert_preset].backend)
    tasks = [EvaluateTask(str(work.student(job.student.name) / BEST_CHECKPOINT), job.robot, str(work.evaluation(job.key)), plan.eval_envs,
                          plan.seed + 1, plan.eval_steps, res.backend, res.device, job.knee_scale,
                          record={"student": job.student.name, "robot": job.robot, "knee_scale": job.knee_scale})
             for job in jobs]
    require_done(run_tasks(evaluate_task, tasks, res, lambda t: {"robot": t.robot, "out": t.out}, work.task_log("evaluate")),
                 "evaluations")
    # One evaluation can serve several curves (C1 and C5 share in-class robots): label it here.
    results = [{**read_evaluation(work.evaluation(job.key)), "curve": job.curve, "num_train_robots": len(job.student.robots),
                "data_fraction": job.student.data_fraction} for job in jobs]
    return write_outputs(results, plan, out)
