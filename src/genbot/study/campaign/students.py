"""The campaign's students: those the zoo holds for a plan, and the training of the missing ones
(demonstrations regenerated from the zoo's experts, offline distillation, evaluation on the test
robots and their own), each stored in the zoo as it finishes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from genbot.data.config import CollectConfig
from genbot.experts.config import PRESETS
from genbot.policy.config import BEST_CHECKPOINT
from genbot.resources import Resources
from genbot.study.campaign.design import CurveStudent, deployed, distill_config
from genbot.study.campaign.evaluation import evaluate_resources, evaluations, protocol
from genbot.study.jobs import CollectTask, DistillTask, StudentTask, collect_task, read_evaluation, require_done, student_task
from genbot.study.layout import StudyLayout
from genbot.study.plan import CountPlan
from genbot.tasks import run_tasks
from genbot.zoo import store


def stored_students(plan: CountPlan, root: Path) -> dict[str, store.Entry]:
    """The zoo's students for this plan, by name, evaluated on every test robot under this plan's
    protocol. Whether each was trained on the plan's schedule is `schedule_mismatch`'s to say (a
    student on another schedule is logged and trained again, and its subset stands)."""
    out: dict[str, store.Entry] = {}
    for path in sorted((root / "student" / plan.name).glob(f"*/{store.ENTRY}")):
        if store.hidden(path.relative_to(root)):
            continue
        entry = store.get(f"student/{plan.name}/{path.parent.name}", root)
        evaluation = entry.data.get("evaluation", {})
        if evaluation.get("protocol") == protocol(plan) and set(plan.robot_ids(plan.test)) <= set(evaluation.get("test", {})):
            out[path.parent.name] = entry
    return out


def robots_of(entries: dict[str, store.Entry]) -> dict[str, tuple[str, ...]]:
    """Each stored student's training robots, by name: the subsets a later design keeps."""
    return {name: tuple(entry.data.get("robots", ())) for name, entry in entries.items()}


def trained_as(entry: store.Entry | None, student: CurveStudent) -> store.Entry | None:
    """`entry` if it holds this student: the same robots and data fraction."""
    same = entry is not None and (tuple(entry.data.get("robots", ())) == student.robots
                                  and entry.data.get("data_fraction") == student.data_fraction)
    return entry if same else None


def train_students(plan: CountPlan, students: Sequence[CurveStudent], root: Path, students_at: Path, work: StudyLayout, largest: int,
                   resources: Resources, on_stored: Callable[[CurveStudent, store.Entry], None] = lambda s, e: None
                   ) -> list[tuple[CurveStudent, store.Entry]]:
    """Each student with its entry in `students_at`, stored (and passed to `on_stored`) as each
    finishes: demonstrations from the zoo's experts (`root`), then per student one task
    (`jobs.StudentTask`): offline distillation, evaluation on the test robots and its own. The
    students run `resources.distill.workers` at a time, each as soon as a worker is free, since a
    distillation runs on one thread (`genbot.cpu_threads`): two `cpu` URMA students side by side
    made 1.77-1.80x the samples per second of one (benchmarks/side_by_side.py). A student's
    evaluations run in its worker, so its task asks for the larger GPU and CPU request of the
    distill and evaluate stages (under Ray a task sees only the GPUs it asked for). The `deployed`
    student also gets ONNX."""
    collect = resources.collect.resolved(PRESETS[plan.expert_preset].backend)
    collect_cfg = CollectConfig(steps=plan.collect_steps, num_envs=plan.collect_envs, seed=plan.seed + 7, backend=collect.backend,
                                device=collect.device)
    robots = list(dict.fromkeys(rid for student in students for rid in student.robots))
    tasks = [CollectTask(f"{store.PREFIX}{store.expert_id(rid)}", rid, str(work.demo(rid)), collect_cfg, str(root)) for rid in robots]
    require_done(run_tasks(collect_task, tasks, collect, lambda t: {"robot": t.robot}, work.task_log("collect")), "collections")
    distill = resources.distill.resolved()
    jobs, by_out = [], {}
    for student in students:
        key = student.key(plan)
        policy = str(work.student(key) / BEST_CHECKPOINT)
        job = DistillTask(tuple(str(work.demo(rid)) for rid in student.robots), str(work.student(key)), distill_config(plan, student),
                          distill.device, distill.nproc)
        tests, own = plan.robot_ids(plan.test), list(student.robots)
        jobs.append(StudentTask(job, tuple(evaluations(policy, tests + own, work, key, plan, resources))))
        by_out[job.out] = student, tests, own
    stored: list[tuple[CurveStudent, store.Entry]] = []
    log = work.task_log("student")

    def finished(row: dict[str, Any]) -> None:
        log(row)
        if row["status"].startswith("failed"):
            return
        student, tests, own = by_out[row["out"]]
        key = student.key(plan)
        evaluation = {"protocol": protocol(plan), "test": {rid: read_evaluation(work.evaluation(key, rid)) for rid in tests},
                      "train": {rid: read_evaluation(work.evaluation(key, rid)) for rid in own}}
        notes = {"study": plan.name, "curve": student.curve, "count": student.count, "subset_seed": student.seed,
                 "data_fraction": student.data_fraction, "collect": {"steps": plan.collect_steps, "envs": plan.collect_envs}}
        entry = store.add_student(work.student(key), f"{plan.name}/{student.name}", students_at, evaluation=evaluation,
                                  replace=True, notes=notes, onnx=deployed(student, largest))
        stored.append((student, entry))
        on_stored(student, entry)

    evaluate = evaluate_resources(plan, resources)  # a student task runs both stages, so it asks for both
    pool = replace(distill, gpus=max(distill.gpus, evaluate.gpus), cpus=max(distill.cpus, evaluate.cpus))
    require_done(run_tasks(student_task, jobs, pool, lambda t: {"out": t.distill.out}, finished), "students")
    return stored


def drop_stale_onnx(students: Sequence[CurveStudent], kept: Mapping[str, store.Entry], root: Path) -> None:
    """ONNX only where `deployed` at the largest count the zoo holds a seed-0 student of: the other
    seeds and smaller counts drop it, while a larger count not yet trained (a stop, `--max-students`,
    a failure) leaves the zoo's deployed student its ONNX."""
    largest = max((s.count for s in students if s.curve == "C2" and s.seed == 0 and s.name in kept), default=0)
    for student in students:
        if student.name in kept and not deployed(student, largest):
            store.drop_file(kept[student.name].id, store.ONNX_FILE, root)
