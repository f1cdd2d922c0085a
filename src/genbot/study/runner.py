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

from genbot.errors import GenbotError
from genbot.generate.tables import CLASSES
from genbot.io import atomic_write_json, read_json
from genbot.study.layout import StudyLayout, slug
from genbot.study.plan import Plan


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
    from genbot.generate.variants import parse_id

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


def _restricted_knees(robot_id: str) -> list[str]:
    from genbot.generate.variants import parse_id

    return [f"{leg}_knee_joint" for leg in parse_id(robot_id).joint_limit.legs]


def run_study(plan: Plan, out: Path, executor: str = "local", workers: int = 1, log: Callable[[str], None] = print) -> dict:
    from genbot.data.config import CollectConfig
    from genbot.data.demos import collect
    from genbot.deploy.transfer import restrict_joints
    from genbot.distill.config import DistillConfig
    from genbot.distill.train import distill
    from genbot.experts.config import PRESETS
    from genbot.experts.evaluate import evaluate
    from genbot.experts.fanout import run_experts
    from genbot.experts.policy import ExpertPolicy
    from genbot.generate.importer import import_robot
    from genbot.host import check_device
    from genbot.policy.config import URMA_PRESETS
    from genbot.policy.student import URMAPolicy
    from genbot.study.report import write_outputs

    backend = PRESETS[plan.expert_preset].backend  # a gpu plan on a machine without one fails here, not at stage 1
    try:
        check_device(backend, "cuda:0" if backend == "warp" else "cpu")
    except GenbotError as e:
        raise GenbotError(f"plan {plan.name}: expert_preset {plan.expert_preset} runs on the {backend} backend: {e}") from None
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "plan.json", plan.to_dict())
    work = StudyLayout(out)
    pool = students(plan)
    train_robots = sorted({r for s in pool.values() for r in s.robots})
    log(f"stage 1/4: experts for {len(train_robots)} training robots")
    rows = run_experts(train_robots, work.experts, plan.expert_preset, executor, workers=workers,
                       iterations=plan.expert_iterations, num_envs=plan.expert_envs)
    failed = [r for r in rows if r["status"].startswith("failed")]
    if failed:
        log(f"  {len(failed)} experts failed; their robots are left out: {', '.join(r['robot'] for r in failed)}")
    ok = {r["robot"] for r in rows if not r["status"].startswith("failed")}

    log("stage 2/4: demonstrations")
    files = {}
    for rid in sorted(ok):
        files[rid] = collect(ExpertPolicy(work.expert(rid)), import_robot(rid), work.demo(rid),
                             CollectConfig(steps=plan.collect_steps, num_envs=plan.collect_envs, seed=plan.seed), rid)

    unique = {s.name: s for s in pool.values()}
    log(f"stage 3/4: {len(unique)} students")
    model = URMA_PRESETS["tiny" if plan.small_model else "paper"]
    for name, student in unique.items():
        folder = work.student(name)
        if (folder / "metrics.json").is_file():
            continue
        cfg = DistillConfig(epochs=plan.distill_epochs, buffer_slices=plan.distill_buffer_slices, repeat=plan.distill_repeat,
                            env_fraction=student.data_fraction, seed=plan.seed, model=model)
        robots = [files[r] for r in student.robots if r in files]
        distill(robots, folder, cfg, resume=(folder / "latest.pt").exists())
        log(f"  {name}: {len(robots)} robots")

    jobs = eval_jobs(plan, pool)
    log(f"stage 4/4: {len(jobs)} evaluations")
    results = []
    for job in jobs:
        path = work.evaluation(job.key)
        if not path.is_file():
            robot = import_robot(job.robot)
            if job.knee_scale is not None:
                robot = restrict_joints(robot, {k: job.knee_scale for k in _restricted_knees(job.robot)})
            policy = URMAPolicy(work.student(job.student.name) / "best.pt")
            r = evaluate(policy, robot, job.robot, num_envs=plan.eval_envs, seed=plan.seed + 1, max_steps=plan.eval_steps)
            atomic_write_json(path, {"student": job.student.name, "robot": job.robot, "knee_scale": job.knee_scale,
                                     **r.summary()})
        # One evaluation can serve several curves (C1 and C5 share in-class robots): label it here.
        results.append({**read_json(path), "curve": job.curve, "num_train_robots": len(job.student.robots),
                        "data_fraction": job.student.data_fraction})
    return write_outputs(results, plan, out)
