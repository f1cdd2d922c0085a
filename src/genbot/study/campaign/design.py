"""The count curve's design: which students the passed experts allow (per count, `seeds` subsets
that stand as the zoo grows, and the C8 control), the order they are trained in, and how each is
distilled, with the check that a stored student was trained on that schedule."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from typing import Mapping, Sequence

import numpy as np

from genbot.distill.config import DistillConfig
from genbot.policy.config import URMA_PRESETS
from genbot.study.plan import CountPlan
from genbot.zoo import store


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


def distill_epochs(plan: CountPlan, student: CurveStudent) -> int:
    """`plan.distill_epochs`, raised until the student sees `plan.distill_min_robot_epochs` passes'
    worth of one robot's demonstrations (it holds `count x data_fraction` robots' worth)."""
    passes = plan.distill_min_robot_epochs / (student.count * student.data_fraction)
    return max(plan.distill_epochs, math.ceil(round(passes, 6)))  # rounded: 12 x (1/12) and 7 / 0.7 are off in floats


def distill_config(plan: CountPlan, student: CurveStudent) -> DistillConfig:
    """How `plan` distils `student`: what training runs and what a stored student is checked against."""
    return DistillConfig(mode=plan.distill_mode, epochs=distill_epochs(plan, student), learning_rate=plan.distill_learning_rate,
                         buffer_slices=plan.distill_buffer_slices, env_fraction=student.data_fraction,
                         description_noise=plan.distill_description_noise,
                         seed=plan.seed + student.seed, model=URMA_PRESETS[plan.model])


def schedule_mismatch(entry: store.Entry, plan: CountPlan, student: CurveStudent) -> list[str]:
    """The settings in which a stored student's training differs from what `plan` would run now
    (as "epochs 5, the plan's 1"); empty where it matches. A curve must not mix schedules, so a
    change to the plan's distillation retrains its students instead of keeping them silently.
    A setting added to `DistillConfig` after an entry was stored counts at its default there (the
    entry trained without it). Entries stored before the full config was recorded are compared on
    what they record: the epochs, the batch mode and the URMA widths, and no description noise
    (it came after)."""
    want = json.loads(json.dumps(asdict(distill_config(plan, student))))
    have = entry.data.get("config")
    if have is not None:
        have = {**json.loads(json.dumps(asdict(DistillConfig()))), **have}
    else:
        have = {"epochs": entry.data.get("distill", {}).get("epochs"), "mode": entry.data.get("distill", {}).get("mode"),
                "model": entry.data.get("model_config"), "description_noise": 0.0}
    differ = [f"{k} {have[k]}, the plan's {want[k]}" if not isinstance(want[k], dict) else f"another {k}"
              for k in have if k in want and have[k] != want[k]]
    collect = entry.data.get("collect")
    if collect is not None:
        plan_collect = {"steps": plan.collect_steps, "envs": plan.collect_envs}
        differ += [f"collect {k} {collect.get(k)}, the plan's {v}" for k, v in plan_collect.items() if collect.get(k) != v]
    return differ


def deployed(student: CurveStudent, largest: int) -> bool:
    """Whether `student` keeps ONNX in the zoo: seed 0 of the C2 students at the `largest` count, the
    study's result and the one filmed and transferred. Any other student's 2 MB export would crowd
    the zoo's budget; `genbot export` makes it from the safetensors when it is wanted."""
    return student.curve == "C2" and student.count == largest and student.seed == 0
