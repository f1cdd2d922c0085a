"""Benchmark: the `cpu` URMA against the paper-size URMA as the CPU study's student (issue 26).

Both students are made by the study's own code (`study.campaign.students.train_students`) from the same
demonstrations of the given zoo experts, with the `cpu-quadruped` plan's schedule (collection,
offline distillation, seed) and evaluated under its protocol on its 24 test quadrupeds and on the
experts' own robots; only the plan's `model` differs. Prints, per size: distillation wall time and
samples/s, the mean held-out return, the mean on the training robots and its ratio to the
experts' own; then the held-out difference (paper - cpu) with a 95 % interval from a paired
bootstrap over test robots, and each test robot's pair of returns.
A size the zoo already holds a plan student of (the same robots in the same order, the plan's
schedule and protocol, this size's widths, all of the data) is read from its entry, not trained
again: the study's `n06-s0` is the `cpu` side at its six robots.
`--epochs E1 E2 ...` compares, instead, the plan's own student at exactly those distillation epoch
counts (the plan's floor on passes over one robot's worth of data set aside; the cosine schedule
spans each run's own steps), each against the first: does more training on
the same robots buy or cost held-out return?
`--description-noise S1 S2 ...` compares the plan's student at these `distill_description_noise`
levels (0 is the plan's own, read from the zoo where it holds it), each against the first.
Run: .venv/bin/python benchmarks/student_size.py quadruped/11 quadruped/179 quadruped/274 [--epochs 1 2 5 | --description-noise 0 0.1]
     [--seed S] [--work DIR] [--json F]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from genbot.generate.variants import RobotId
from genbot.host import machine_line
from genbot.io import read_json
from genbot.study.campaign.design import CurveStudent, distill_epochs, schedule_mismatch
from genbot.study.campaign.experts import expert_return
from genbot.study.campaign.students import stored_students, train_students
from genbot.study.layout import StudyLayout
from genbot.study.plan import COUNT_PLANS, CountPlan
from genbot.zoo import store


def stored(plan: CountPlan, student: CurveStudent, zoo: Path) -> store.Entry | None:
    """The zoo's student of `plan` on exactly `student`'s robots with all of their data, distilled as
    `plan` distils (the campaign's own check, `schedule_mismatch`). Only an entry that records its
    whole config counts: an older one does not record its seed, and a student of another seed is
    another sample (n06-s1 of seed 1 stood in for seed 0 on 2026-12-22: 7.80 against a seed-0
    8.92 at 2 epochs, where seed 1's 2-epoch student scores 7.39)."""
    for entry in stored_students(plan, zoo).values():
        if (tuple(entry.data["robots"]) == student.robots and entry.data.get("data_fraction") == 1.0
                and "config" in entry.data and not schedule_mismatch(entry, plan, student)):
            return entry
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="+", help="training robots with zoo experts, e.g. quadruped/11")
    parser.add_argument("--plan", default="cpu-quadruped")
    parser.add_argument("--epochs", type=int, nargs="+", help="compare the plan's student at these epoch counts instead of two sizes")
    parser.add_argument("--description-noise", type=float, nargs="+",
                        help="compare the plan's student at these description-noise levels instead of two sizes")
    parser.add_argument("--seed", type=int, default=0,
                        help="the subset seed of the plan's student to pair with (its distillation seed is the plan's seed + this; default 0)")
    parser.add_argument("--work", help="work folder (demonstrations, students, evaluations; reused when run again)")
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    base = COUNT_PLANS[args.plan]
    zoo = store.default_root()
    robots = tuple(str(RobotId.parse(r)) for r in args.robots)
    experts = {r: expert_return(store.get(store.expert_id(r), zoo)) for r in robots}
    print(machine_line())
    print(f"plan {base.name}: {distill_epochs(base, CurveStudent('size', len(robots), args.seed, robots))} epochs {base.distill_mode}, lr {base.distill_learning_rate:g}, "
          f"{base.collect_steps} x {base.collect_envs} demonstration steps per robot; evaluation {base.eval_envs} envs x {base.eval_steps} steps")
    print("experts on their own robots: " + ", ".join(f"{r} {v:.2f}" for r, v in experts.items()))
    work = Path(args.work or tempfile.mkdtemp(prefix="student_size_"))
    student = CurveStudent("size", len(robots), args.seed, robots)
    if args.epochs:
        variants = {f"{e} epochs": replace(base, distill_epochs=e, distill_min_robot_epochs=1) for e in args.epochs}
    elif args.description_noise:
        variants = {f"noise {n:g}": replace(base, distill_description_noise=n) for n in args.description_noise}
    else:
        variants = {f"{size} URMA": replace(base, model=size) for size in ("cpu", "paper")}
    results = {}
    for label, plan in variants.items():
        entry = stored(plan, student, zoo)
        if entry is not None:
            print(f"{label}: read from the zoo ({entry.id}, distilled on {entry.data['machine']})")
            cost = entry.data["distill"]
        else:
            layout = StudyLayout(work)
            (_, entry), = train_students(plan, [student], zoo, work / "zoo", layout, largest=0, resources=base.resources)
            history = read_json(layout.student(student.key(plan)) / "metrics.json")["history"]
            cost = {k: sum(h[k] for h in history) for k in ("samples", "train_seconds")}
        seconds, rate = cost["train_seconds"], cost["samples"] / cost["train_seconds"]
        test = {r: v["mean_return"] for r, v in entry.data["evaluation"]["test"].items()}
        train = {r: v["mean_return"] for r, v in entry.data["evaluation"]["train"].items()}
        results[label] = {"test": test, "train": train, "seconds": seconds, "samples_per_second": rate, "entry": entry.id}
        own = float(np.mean(list(experts.values())))
        print(f"{label}: distillation {seconds:5.0f} s, {results[label]['samples_per_second']:6.0f} samples/s; "
              f"held-out mean {np.mean(list(test.values())):.2f}; own robots {np.mean(list(train.values())):.2f} = "
              f"{np.mean(list(train.values())) / own:.2f}x the experts' {own:.2f}", flush=True)
    first, *others = results
    tests = list(results[first]["test"])
    rng = np.random.default_rng(0)
    differences = {}
    for other in others:
        diff = np.array([results[other]["test"][r] - results[first]["test"][r] for r in tests])
        boots = [diff[rng.integers(0, len(diff), len(diff))].mean() for _ in range(10_000)]
        lo, hi = np.percentile(boots, [2.5, 97.5])
        differences[other] = {"mean": float(diff.mean()), "ci95": [float(lo), float(hi)]}
        print(f"held-out {other} - {first}: {diff.mean():+.2f} (95 % interval {lo:+.2f} to {hi:+.2f}, paired bootstrap over "
              f"{len(tests)} test robots; one subset and seed, so seed-to-seed spread is not in it)")
    for r in tests:
        print(f"  {r:15s} " + "  ".join(f"{label} {results[label]['test'][r]:6.2f}" for label in results))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine_line(), "experts": experts, "results": results, "differences": differences}, f, indent=1)


if __name__ == "__main__":
    main()
