"""`run_campaign`: the stages in order (experts, the gate, students, the report), each skipped
where the zoo already holds its result."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from genbot.errors import GenbotError
from genbot.experts.config import PRESETS
from genbot.resources import Resources
from genbot.study.campaign.clips import clips
from genbot.study.campaign.design import CurveStudent, design, schedule_mismatch, training_order
from genbot.study.campaign.evaluation import baseline
from genbot.study.campaign.experts import expert_entries, expert_return, train_missing
from genbot.study.campaign.report import write_outputs
from genbot.study.campaign.students import drop_stale_onnx, robots_of, stored_students, train_students, trained_as
from genbot.study.layout import StudyLayout
from genbot.study.plan import CountPlan
from genbot.tasks import study_session
from genbot.zoo import store


def run_campaign(plan: CountPlan, out: Path, root: Path | None = None, work: Path | None = None, from_zoo: bool = False,
                 max_experts: int | None = None, experts_only: bool = False, resources: Resources | None = None,
                 log: Callable[[str], None] = print, student_root: Path | None = None,
                 max_pool: int | None = None, transfer_robots: tuple[Path, ...] = (), num_cpus: int | None = None,
                 max_students: int | None = None) -> dict[str, Any]:
    """`student_root` keeps students and the baseline apart from the experts' zoo (the main job
    reads the repository's zoo and writes into its own folder); `max_pool` caps the passed experts
    the curve uses, and the counts with them; `max_students` caps the students trained this time
    (in `training_order`; the report shows every student the zoo holds); `transfer_robots`
    (URDF/MJCF files) get a zero-shot evaluation and a clip of the largest student in the report.
    `resources` (default: the plan's) say where each stage runs, checked before any work; one Ray
    session serves every stage that uses Ray, `num_cpus` capping a Ray started here."""
    resources = resources or plan.resources
    run = lambda: _campaign(plan, out, root, work, resources, log, from_zoo=from_zoo, max_experts=max_experts,  # noqa: E731
                            max_students=max_students, experts_only=experts_only, student_root=student_root, max_pool=max_pool,
                            transfer_robots=transfer_robots)
    if from_zoo:
        return run()
    with study_session(resources, PRESETS[plan.expert_preset].backend, f"plan {plan.name}: resources", num_cpus):
        return run()


def _campaign(plan: CountPlan, out: Path, root: Path | None, work: Path | None, resources: Resources, log: Callable[[str], None], *,
              from_zoo: bool, max_experts: int | None, max_students: int | None, experts_only: bool, student_root: Path | None,
              max_pool: int | None, transfer_robots: tuple[Path, ...]) -> dict[str, Any]:
    root = Path(root or store.default_root())
    work = StudyLayout(Path(work or Path("runs") / plan.name))
    students_at = Path(student_root or root)
    if not from_zoo and max_experts != 0:
        train_missing(plan, root, work, max_experts, resources, log)
    experts, beyond = expert_entries(plan, root)
    passed = [r for r, e in experts.items() if plan.passes(expert_return(e))]
    log(f"stage 2/4: {len(experts)} experts in the zoo for this plan's order, {len(passed)} at or above the gate {plan.gate:g}"
        + (f"; {len(beyond)} more beyond the first missing one, unused: {', '.join(beyond)}" if beyond else ""))
    if experts_only:
        return {"experts": len(experts), "passed": len(passed)}
    if max_pool is not None:
        passed = passed[:max_pool]
        plan = replace(plan, counts=(len(passed),)) if passed else plan
    stored = stored_students(plan, students_at)
    students = design(plan, passed, robots_of(stored))
    largest = max((s.count for s in students if s.curve == "C2"), default=0)
    log(f"stage 3/4: {len(students)} students" + (" (from the zoo)" if from_zoo else ""))
    kept = {}
    for s in students:
        if (e := trained_as(stored.get(s.name), s)) is None:
            continue
        if differ := schedule_mismatch(e, plan, s):
            log(f"  {e.id}: distilled with {'; '.join(differ)}: left out" + ("" if from_zoo else ", trained again"))
            continue
        kept[s.name] = e
    todo = [] if from_zoo else [s for s in training_order(students) if s.name not in kept][:max_students]
    def stored_one(student: CurveStudent, entry: store.Entry) -> None:
        for stale in (out / "clips").glob(f"{student.name}_*"):  # clips and transfer records of the entry it replaced
            stale.unlink()
        test = entry.data["evaluation"]["test"]
        log(f"  {entry.id}: {np.mean([r['mean_return'] for r in test.values()]):.2f} mean on {len(test)} test robots")
        kept[student.name] = entry

    failed = None
    if todo:
        try:
            train_students(plan, todo, root, students_at, work, largest, resources, stored_one)
        except GenbotError as e:  # the students that finished are stored: report them, then say what failed
            failed = e
            log(f"  {e}; the report shows what the zoo holds")
    if not from_zoo:
        drop_stale_onnx(students, kept, students_at)
    entries = {s.name: kept[s.name] for s in training_order(students) if s.name in kept}
    missing = [s.name for s in students if s.name not in entries]
    if missing:
        log(f"  not in the zoo on the plan's schedule, left out of the report: {', '.join(missing)}")
    log("stage 4/4: report")
    result = write_outputs(plan, out, experts, passed, beyond, students, entries, baseline(plan, students_at, work, from_zoo, resources),
                           lambda summary: clips(plan, summary, entries, out, transfer_robots, from_zoo))
    if failed is not None:
        raise failed
    return result
