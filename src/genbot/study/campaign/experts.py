"""The campaign's experts: the zoo's trained prefix of the plan's order, the queue of what to train
next (second chances, then missing robots), and the training itself, each expert stored in the zoo
as it lands and the running ones kept as unfinished when a stop cuts them short."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

from genbot.errors import GenbotError
from genbot.experts.fanout import ExpertJob, run_experts
from genbot.io import read_json
from genbot.resources import Resources
from genbot.study.layout import StudyLayout
from genbot.study.plan import CountPlan
from genbot.tasks import Stopped
from genbot.zoo import store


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


def furthest_state(plan: CountPlan, root: Path, rid: str) -> str | None:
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
    first pass and those nearest the gate pass most often, while a 3-knee robot's first pass rarely
    does (docs/experiments/2026-12-22d-two-epochs-twice-second-chances-first.md)."""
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
        if second_chance and plan.passes(expert_return(entry)):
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
        if source := furthest_state(plan, root, r):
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
        kept = furthest_state(plan, root, job.robot_id)
        if kept is not None and int(load_checkpoint(run / LATEST)["iter"]) + 1 <= int(store.get(kept, root).data["iterations"]):
            continue
        try:
            entry = store.add_unfinished(run, root)
        except GenbotError as e:
            log(f"  {job.robot_id}: not kept as unfinished ({e})")
            continue
        log(f"  {entry.id}: kept at {entry.data['iterations']} of {entry.data['target_iterations']} iterations; "
            "a study on any machine goes on from it")
