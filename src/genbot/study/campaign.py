"""Run a `CountPlan` on a zoo: experts accumulate in the zoo one by one, students and their
evaluations join it, and the curve is rebuilt from whatever the zoo holds (issue 25).

Stages, each resumable and each skipped where the zoo already has its result:
1. experts: the first `max_experts` of `training_queue` (below-gate experts' second chances, then
   the training robots the zoo lacks, in plan order) are trained and added to the zoo with their
   evaluation under the zoo's protocol (a run kept in the zoo as unfinished,
   `store.add_unfinished`, goes on from its state instead of from scratch);
2. the gate: the curve uses the longest prefix of the plan's training order present in the zoo
   (so a later expert never reshuffles earlier subsets), and of it the experts at or above the gate;
3. students: per count, `seeds` subsets of the passed experts (disjoint blocks in plan order while
   they fit, else a seeded draw; a subset the zoo already holds a student for stands while its
   robots pass, so neither a second chance that passes nor a grown pool undoes trained students),
   plus the C8 students that share one robot's data volume;
   demonstrations are regenerated from the zoo experts (cheap, never stored), each student is
   distilled offline, evaluated on the test robots and on its own robots, and stored in the zoo
   with those evaluations (`student/<plan>/<name>`);
4. the report (`study.campaign_report`).

`from_zoo` does no training and no evaluation: it rebuilds the report from the zoo's entries and
the zero-action baseline the zoo keeps at `study/<plan>/baseline.json`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from genbot.data.config import CollectConfig
from genbot.distill.config import DistillConfig
from genbot.errors import GenbotError
from genbot.experts.config import PRESETS
from genbot.experts.fanout import ExpertJob, run_experts
from genbot.generate.importer import import_robot
from genbot.io import atomic_write_json, read_json
from genbot.policy.config import URMA_PRESETS
from genbot.resources import Resources, StageResources
from genbot.study.campaign_report import write_outputs
from genbot.study.jobs import (ZERO_ACTION, CollectTask, DistillTask, EvaluateTask, StudentTask, collect_task, evaluate_task,
                               read_evaluation, require_done, student_task)
from genbot.study.layout import StudyLayout, slug
from genbot.study.plan import CountPlan
from genbot.tasks import Stopped, run_tasks, study_session
from genbot.zoo import store

BASELINE = "baseline.json"


def student_name(curve: str, count: int, seed: int) -> str:
    """A curve student's name in the zoo: `n04-s1` (C2), `data-n06` (C8, one per count)."""
    return f"n{count:02d}-s{seed}" if curve == "C2" else f"data-n{count:02d}"


@dataclass(frozen=True)
class CurveStudent:
    """One student of the curve: `curve` C2 (all of each robot's data) or C8 (one robot's data
    volume shared by `count` robots)."""

    curve: str
    count: int
    seed: int
    robots: tuple[str, ...]
    data_fraction: float = 1.0

    @property
    def name(self) -> str:
        return student_name(self.curve, self.count, self.seed)

    def key(self, plan: CountPlan) -> str:
        """The name plus a hash of what it is trained on and how: the demonstrations' size and the whole
        `distill_config` (its defaults and the URMA's widths included, what `schedule_mismatch`
        compares), so a work folder never mixes two designs."""
        schedule = json.dumps({"collect": [plan.collect_steps, plan.collect_envs], "distill": asdict(distill_config(plan, self))},
                              sort_keys=True)
        digest = hashlib.sha256(f"{self.robots}|{self.data_fraction:g}|{schedule}".encode()).hexdigest()[:8]
        return f"{self.name}-{digest}"


def _stands(subset: tuple[str, ...] | None, count: int, passed: list[str]) -> bool:
    """Whether an earlier design's subset still serves for `count` robots: all its robots pass."""
    return subset is not None and len(subset) == count and set(subset) <= set(passed)


def draw_subsets(passed: list[str], count: int, seeds: int, seed: int,
                 kept: Sequence[tuple[str, ...] | None] = ()) -> list[tuple[str, ...]]:
    """`seeds` different subsets of `count` robots (one when `count` is the whole pool). `kept[s]`,
    where given, is seed s's subset from an earlier design (a student trained on it): it stands
    while all its robots pass. The others are disjoint blocks of the plan order while they fit and
    differ from the kept ones, so they stay fixed as the zoo grows; else a seeded draw, kept
    different from the other subsets where the pool allows."""
    if count > len(passed):
        return []
    if count == len(passed):
        return [tuple(passed)]
    standing = [k if _stands(k, count, passed) else None for k in [*kept, *[None] * seeds][:seeds]]
    subsets: list[tuple[str, ...]] = []
    rng = np.random.default_rng([seed, count])
    for s in range(seeds):
        taken = set(subsets) | {k for k in standing if k is not None}
        block = tuple(passed[s * count : (s + 1) * count])
        if standing[s] is not None and standing[s] not in subsets:
            subsets.append(standing[s])
            continue
        if (s + 1) * count <= len(passed) and block not in taken:
            subsets.append(block)
            continue
        for _ in range(100):
            pick = tuple(passed[i] for i in sorted(rng.choice(len(passed), count, replace=False)))
            if pick not in taken:
                break
        subsets.append(pick)
    return subsets


def design(plan: CountPlan, passed: list[str], kept: Mapping[str, tuple[str, ...]] | None = None) -> list[CurveStudent]:
    """Every student the passed experts allow: C2 per count and seed, C8 at fixed data volume.
    `kept`: the robots of the students the zoo already holds, by name (they stand while their
    robots pass: `draw_subsets`)."""
    kept = kept or {}
    out = []
    for n in plan.counts:
        earlier = [kept.get(student_name("C2", n, s)) for s in range(plan.seeds)]
        out += [CurveStudent("C2", n, s, robots) for s, robots in enumerate(draw_subsets(passed, n, plan.seeds, plan.seed, earlier))]
    for n in plan.data_counts:
        if 1 < n <= len(passed):
            held = kept.get(student_name("C8", n, 0))
            out.append(CurveStudent("C8", n, 0, held if held is not None and _stands(held, n, passed) else tuple(passed[:n]), 1.0 / n))
    return out


def training_order(students: list[CurveStudent]) -> list[CurveStudent]:
    """The order the students are trained in: seed 0 of every count first, so a stop leaves a whole
    curve; then the C8 control; then the further seeds, count by count."""
    return sorted(students, key=lambda s: (s.seed if s.curve == "C2" else 0.5, s.count))


def expert_entries(plan: CountPlan, root: Path) -> tuple[dict[str, store.Entry], list[str]]:
    """The zoo's experts for the plan's longest trained prefix, and the plan robots the zoo holds
    beyond that prefix (reported, not used)."""
    have: dict[str, store.Entry] = {}
    for rid in plan.robot_ids(plan.train):
        entry_id = store.expert_id(rid)
        if store.has(entry_id, root):
            have[rid] = store.get(entry_id, root)
    prefix: dict[str, store.Entry] = {}
    for rid in plan.robot_ids(plan.train):
        if rid not in have:
            break
        prefix[rid] = have[rid]
    return prefix, [r for r in have if r not in prefix]


def expert_return(entry: store.Entry) -> float:
    return float(entry.data["evaluation"]["mean_return"])


def _in_zoo(root: Path, rid: str) -> bool:
    """Whether the zoo holds an expert entry for `rid`."""
    return store.has(store.expert_id(rid), root)


def _extendable(plan: CountPlan, root: Path, rid: str) -> bool:
    """Whether the zoo's expert for `rid` is below the gate with its second chance still to come."""
    if not _in_zoo(root, rid):
        return False
    entry = store.get(store.expert_id(rid), root)
    return plan.second_chance_to_come(expert_return(entry), int(entry.data["iterations"]))


def _furthest_state(plan: CountPlan, root: Path, rid: str) -> str | None:
    """The zoo entry to continue `rid`'s training from: of its expert entry (a below-gate expert's
    state, kept for its second chance) and its unfinished run, the one furthest along that holds a
    training state from the plan's preset and seed (another's would be resumed under this plan's
    name); None where neither does."""
    entries = [store.get(i, root) for i in (store.unfinished_id(rid), store.expert_id(rid)) if store.has(i, root)]
    usable = [e for e in entries if store.STATE_FILE in e.data["files"]
              and store.lineage(e.data) == (plan.expert_preset, plan.expert_seed)]
    return max(usable, key=lambda e: int(e.data["iterations"])).id if usable else None


def training_queue(plan: CountPlan, root: Path) -> list[str]:
    """The robots `train_missing` works on, in order: those below the gate with a second chance to
    come, nearest the gate first, then those the zoo lacks, in plan order. A below-gate expert
    waits in the zoo with its 5 MB training state, and the zoo must stay under 60 MB: when first
    passes came first, four such states (20 MB) piled up over stopped sessions. A pass adds a robot
    to the curve's pool either way (a second chance's robot is in the trained prefix unless an
    earlier robot is missing), and it costs about the same per pass: a second chance costs 1.5x a
    first pass, those just below the gate (/60 19.79, /117 19.95) passed at 24.88 and 29.01, and a
    first pass of a 3-knee robot passed 1 time in 5."""
    robots = plan.robot_ids(plan.train)
    below = [r for r in robots if _extendable(plan, root, r)]
    return sorted(below, key=lambda r: -expert_return(store.get(store.expert_id(r), root))) + [r for r in robots if not _in_zoo(root, r)]


def tidy_states(plan: CountPlan, root: Path, log: Callable[[str], None]) -> None:
    """Drop the 5 MB training states nothing will resume: those of an expert with no second chance to
    come (passed, or finished at `expert_extend_to`), and an unfinished run of such an expert or one
    whose target the expert's entry has reached. `train_missing` drops them as each expert lands; a
    kill between storing the entry and the drop leaves them behind."""
    for rid in plan.robot_ids(plan.train):
        if not _in_zoo(root, rid):
            continue
        entry, extendable = store.get(store.expert_id(rid), root), _extendable(plan, root, rid)
        if store.STATE_FILE in entry.data["files"] and not extendable:
            store.drop_file(entry.id, store.STATE_FILE, root)
            log(f"  {entry.id}: its training state dropped (no second chance to come)")
        unfinished = store.unfinished_id(rid)
        if store.has(unfinished, root) and (not extendable or store.get(unfinished, root).data["target_iterations"]
                                            <= entry.data["iterations"]):
            store.remove(unfinished, root)
            log(f"  {unfinished}: removed (its expert needs no more training from it)")


def train_missing(plan: CountPlan, root: Path, work: StudyLayout, max_experts: int | None, resources: Resources,
                  log: Callable[[str], None]) -> None:
    """Work on the next `max_experts` (None: all) robots of `training_queue`: train the missing ones
    and take the below-gate ones on to `expert_extend_to` iterations, side by side in one pool; a
    newly trained one below the gate goes on to its second chance in the same pool at once (on a
    local pool ahead of the first passes still queued), so no core waits for the rest of the batch.
    Each is added to the zoo as it finishes, an extended one in place of its first entry (a stop
    after any expert leaves a usable zoo); SIGTERM or Ctrl-C keeps the running ones as unfinished."""
    tidy_states(plan, root, log)
    pending = training_queue(plan, root)
    todo = pending if max_experts is None else pending[:max_experts]
    if not todo:
        return

    def added(row: dict[str, Any]) -> None:
        work.task_log("experts")(row)
        if row["status"].startswith("failed"):
            log(f"  {row['robot']}: {row['status']}")
            return
        run = work.expert(row["robot"])
        second_chance = plan.expert_extend_to is not None and read_json(run / "metrics.json")["iterations"] < plan.expert_extend_to
        entry = store.add_expert(run, root, envs=plan.expert_eval_envs, replace=True, training_state=second_chance)
        if second_chance and expert_return(entry) >= plan.gate:
            entry = store.drop_file(entry.id, store.STATE_FILE, root)
        store.remove(store.unfinished_id(row["robot"]), root)  # its stopped run, if one was kept, is done
        log(f"  {entry.id}: {expert_return(entry):.2f} of 60 after {entry.data['iterations']} iterations (gate {plan.gate:g})")

    def second_chance(row: dict[str, Any]) -> int | None:
        if row["robot"] not in missing or row["status"].startswith("failed") or not _extendable(plan, root, row["robot"]):
            return None
        log(f"  {row['robot']}: below the gate; its second chance, to {plan.expert_extend_to} iterations, is next")
        return plan.expert_extend_to

    from genbot.experts.train import LATEST  # torch: not at import (the CLI's parser reads this module)

    for r in todo:  # where this machine lacks the run, it goes on from the furthest state the zoo keeps
        if (work.expert(r) / LATEST).is_file():
            continue
        if source := _furthest_state(plan, root, r):
            store.restore_run(source, work.expert(r), root)
            log(f"  {source}: training state restored from the zoo")
        elif _in_zoo(root, r):
            log(f"  {store.expert_id(r)}: the zoo keeps no training state of it; its second chance trains from scratch")
    missing = [r for r in todo if not _in_zoo(root, r)]
    budgets = {r: plan.expert_iterations if r in missing else plan.expert_extend_to for r in todo}
    plain = ", ".join(f"{rid} to {n}" for rid, n in budgets.items())
    log(f"stage 1/4: training {len(budgets)} expert(s) ({plan.expert_preset}, iterations: {plain})")
    try:
        run_experts(list(budgets), work.experts, plan.expert_preset, resources.experts, iterations=budgets,
                    num_envs=plan.expert_envs, on_done=added, overrides={"seed": plan.expert_seed}, extend=second_chance,
                    graceful=True)
    except Stopped as stop:
        _keep_unfinished(plan, stop.jobs, root, log)
        raise


def _keep_unfinished(plan: CountPlan, jobs: Sequence[ExpertJob], root: Path, log: Callable[[str], None]) -> None:
    """The experts a stop cut short, each saved at its last finished iteration, as unfinished zoo
    entries, so a study on any machine goes on from them (a stopped session keeps its compute). A
    run no further than the zoo's furthest state of it (stopped before its first new iteration)
    adds nothing, and a second 5 MB copy would count against the zoo's budget."""
    from genbot.experts.train import LATEST, load_checkpoint

    for job in jobs:
        run = Path(job.out)
        if not (run / LATEST).is_file():
            continue  # stopped before its first iteration: nothing to keep
        kept = _furthest_state(plan, root, job.robot_id)
        if kept is not None and int(load_checkpoint(run / LATEST)["iter"]) + 1 <= int(store.get(kept, root).data["iterations"]):
            continue
        try:
            entry = store.add_unfinished(run, root)
        except GenbotError as e:
            log(f"  {job.robot_id}: not kept as unfinished ({e})")
            continue
        log(f"  {entry.id}: kept at {entry.data['iterations']} of {entry.data['target_iterations']} iterations; "
            "a study on any machine goes on from it")


RECORD = ("mean_return", "std_return", "fall_fraction", "mean_length")
"""What an evaluation keeps of its summary, in the zoo's entries and the report."""


def _record(result) -> dict[str, float]:
    s = result.summary()
    return {k: s[k] for k in RECORD}


def protocol(plan: CountPlan) -> dict[str, Any]:
    return {"curriculum": 1.0, "max_steps": plan.eval_steps, "envs": plan.eval_envs, "seed": plan.seed + 1, "return": "until the first fall"}


def _evaluate_resources(plan: CountPlan, resources: Resources) -> StageResources:
    return resources.evaluate.resolved(PRESETS[plan.expert_preset].backend)


def _evaluations(policy: str, robots: list[str], work: StudyLayout, name: str, plan: CountPlan,
                 resources: Resources) -> list[EvaluateTask]:
    """One task per robot for `policy` (a checkpoint, or ZERO_ACTION) under the zoo's protocol, each
    cached at `work.evaluation(name, robot)` as it finishes (a killed evaluation resumes)."""
    res = _evaluate_resources(plan, resources)
    return [EvaluateTask(policy, rid, str(work.evaluation(name, rid)), plan.eval_envs, plan.seed + 1, plan.eval_steps, res.backend,
                         res.device, keep=RECORD) for rid in robots]


def _evaluate_all(policy: str, robots: list[str], work: StudyLayout, name: str, plan: CountPlan,
                  resources: Resources) -> dict[str, dict[str, float]]:
    """One record per robot for `policy`, the robots evaluated side by side."""
    tasks = _evaluations(policy, robots, work, name, plan, resources)
    require_done(run_tasks(evaluate_task, tasks, _evaluate_resources(plan, resources),
                           lambda t: {"robot": t.robot, "out": t.out}, work.task_log("evaluate")), "evaluations")
    return {rid: read_evaluation(work.evaluation(name, rid)) for rid in robots}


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
            "test": _evaluate_all(ZERO_ACTION, tests, work, "baseline", plan, resources)}
    atomic_write_json(path, data)
    return data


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


def _trained_as(entry: store.Entry | None, student: CurveStudent) -> store.Entry | None:
    """`entry` if it holds this student: the same robots and data fraction."""
    same = entry is not None and (tuple(entry.data.get("robots", ())) == student.robots
                                  and entry.data.get("data_fraction") == student.data_fraction)
    return entry if same else None


def distill_epochs(plan: CountPlan, student: CurveStudent) -> int:
    """`plan.distill_epochs`, raised until the student sees `plan.distill_min_robot_epochs` passes'
    worth of one robot's demonstrations (it holds `count x data_fraction` robots' worth)."""
    passes = plan.distill_min_robot_epochs / (student.count * student.data_fraction)
    return max(plan.distill_epochs, math.ceil(round(passes, 6)))  # rounded: 12 x (1/12) and 7 / 0.7 are off in floats


def distill_config(plan: CountPlan, student: CurveStudent) -> DistillConfig:
    """How `plan` distils `student`: what training runs and what a stored student is checked against."""
    return DistillConfig(mode=plan.distill_mode, epochs=distill_epochs(plan, student), learning_rate=plan.distill_learning_rate,
                         buffer_slices=plan.distill_buffer_slices, env_fraction=student.data_fraction,
                         seed=plan.seed + student.seed, model=URMA_PRESETS[plan.model])


def schedule_mismatch(entry: store.Entry, plan: CountPlan, student: CurveStudent) -> list[str]:
    """The settings in which a stored student's training differs from what `plan` would run now
    (as "epochs 5, the plan's 1"); empty where it matches. A curve must not mix schedules, so a
    change to the plan's distillation retrains its students instead of keeping them silently.
    Entries stored before the full config was recorded are compared on what they record: the
    epochs, the batch mode and the URMA widths."""
    want = json.loads(json.dumps(asdict(distill_config(plan, student))))
    have = entry.data.get("config")
    if have is None:
        have = {"epochs": entry.data.get("distill", {}).get("epochs"), "mode": entry.data.get("distill", {}).get("mode"),
                "model": entry.data.get("model_config")}
    differ = [f"{k} {have[k]}, the plan's {want[k]}" if not isinstance(want[k], dict) else f"another {k}"
              for k in have if k in want and have[k] != want[k]]
    collect = entry.data.get("collect")
    if collect is not None:
        plan_collect = {"steps": plan.collect_steps, "envs": plan.collect_envs}
        differ += [f"collect {k} {collect.get(k)}, the plan's {v}" for k, v in plan_collect.items() if collect.get(k) != v]
    return differ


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
        policy = str(work.student(key) / "best.pt")
        job = DistillTask(tuple(str(work.demo(rid)) for rid in student.robots), str(work.student(key)), distill_config(plan, student),
                          distill.device, distill.nproc)
        tests, own = plan.robot_ids(plan.test), list(student.robots)
        jobs.append(StudentTask(job, tuple(_evaluations(policy, tests + own, work, key, plan, resources))))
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

    evaluate = _evaluate_resources(plan, resources)  # a student task runs both stages, so it asks for both
    pool = replace(distill, gpus=max(distill.gpus, evaluate.gpus), cpus=max(distill.cpus, evaluate.cpus))
    require_done(run_tasks(student_task, jobs, pool, lambda t: {"out": t.distill.out}, finished), "students")
    return stored


def deployed(student: CurveStudent, largest: int) -> bool:
    """Whether `student` keeps ONNX in the zoo: seed 0 of the C2 students at the `largest` count, the
    study's result and the one filmed and transferred. Any other student's 2 MB export would crowd
    the zoo's budget; `genbot export` makes it from the safetensors when it is wanted."""
    return student.curve == "C2" and student.count == largest and student.seed == 0


def drop_stale_onnx(students: Sequence[CurveStudent], kept: Mapping[str, store.Entry], root: Path) -> None:
    """ONNX only where `deployed` at the largest count the zoo holds a seed-0 student of: the other
    seeds and smaller counts drop it, while a larger count not yet trained (a stop, `--max-students`,
    a failure) leaves the zoo's deployed student its ONNX."""
    largest = max((s.count for s in students if s.curve == "C2" and s.seed == 0 and s.name in kept), default=0)
    for student in students:
        if student.name in kept and not deployed(student, largest):
            store.drop_file(kept[student.name].id, store.ONNX_FILE, root)


CLIP_STEPS = 160  # 3.2 s of control, every 4th step kept: a 40-frame GIF of about half a megabyte
CLIP_COMMAND = (0.5, 0.0, 0.0)  # vx, vy, yaw rate


TRANSFER_SPEED = 0.8
"""The cap on each velocity command for a transfer robot (the paper's for the Go2, Sec. 4.4)."""


def clips(plan: CountPlan, summary: dict[str, Any], entries: dict[str, store.Entry], out: Path,
          transfer_robots: tuple[Path, ...] = (), from_zoo: bool = False) -> list[dict[str, Any]]:
    """GIFs of the largest student (seed 0) on its best and worst test robot, on the Go2-like
    quadruped/8 where it is a test robot and on each transfer robot (a URDF/MJCF it never saw,
    evaluated zero-shot under the protocol with commands capped at TRANSFER_SPEED), each captioned
    with its return; kept when present. A transfer evaluation is kept beside its clip, so
    `--from-zoo` reuses it and never evaluates."""
    from genbot.deploy.transfer import transfer
    from genbot.experts.play import play
    from genbot.policy.student import URMAPolicy

    if not summary["points"]:
        return []
    largest = summary["points"][-1]["count"]
    name = f"n{largest:02d}-s0"
    if name not in entries:
        return []
    test = entries[name].data["evaluation"]["test"]
    ranked = sorted(test, key=lambda r: test[r]["mean_return"])
    picks = [("best", ranked[-1], test[ranked[-1]]["mean_return"]), ("worst", ranked[0], test[ranked[0]]["mean_return"])]
    reference = f"{plan.robot_class}/0008"
    if reference in test and reference not in (ranked[0], ranked[-1]):
        picks.append(("the Go2-like reference", reference, test[reference]["mean_return"]))
    policy = None
    for file in transfer_robots:
        record = out / "clips" / f"{name}_transfer_{Path(file).stem}.json"
        if not record.is_file():
            if from_zoo:
                continue
            policy = policy or URMAPolicy(entries[name].weights)
            r = transfer(policy, import_robot(str(file)), Path(file).name, max_speed=TRANSFER_SPEED, num_envs=plan.eval_envs,
                         seed=plan.seed + 1)
            atomic_write_json(record, {"robot": Path(file).name, "max_speed": TRANSFER_SPEED, **_record(r)})
        picks.append((f"transfer, zero-shot (commands capped at {TRANSFER_SPEED:g} m/s)", str(file), read_json(record)["mean_return"]))
    made = []
    for label, robot, mean_return in picks:
        named = Path(robot).stem if label.startswith("transfer") else slug(robot)
        path = out / "clips" / f"{name}_{'transfer_' if label.startswith('transfer') else ''}{named}.gif"
        if not path.is_file():
            policy = policy or URMAPolicy(entries[name].weights)
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                play(_Commanded(policy, CLIP_COMMAND), import_robot(robot), path, steps=CLIP_STEPS, curriculum=0.0, width=320,
                     height=240, every=4)
            except Exception as e:  # no offscreen GL here: the report is written without its clips, and says why
                return [{"error": f"clips not rendered ({type(e).__name__}: {str(e).splitlines()[0][:160]})"}]
        made.append({"label": label, "robot": Path(robot).name if label.startswith("transfer") else robot, "student": entries[name].id,
                     "mean_return": mean_return, "file": f"clips/{path.name}"})
    for stale in (out / "clips").glob("*"):  # an earlier largest student's clips and records: the report shows this one's
        if not stale.name.startswith(f"{name}_"):
            stale.unlink()
    return made


class _Commanded:
    """A policy run under one fixed velocity command (a clip should show walking, not the MDP's
    random commands)."""

    def __init__(self, policy, command) -> None:
        self.policy, self.command, self.name = policy, command, policy.name

    def act(self, env):
        env.commands[:] = env.commands.new_tensor(self.command)
        return self.policy.act(env)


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
    passed = [r for r, e in experts.items() if expert_return(e) >= plan.gate]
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
        if (e := _trained_as(stored.get(s.name), s)) is None:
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
