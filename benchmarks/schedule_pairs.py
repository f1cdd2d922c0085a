"""Benchmark: the study's students under two distillation schedules, paired student by student.

A redistil (a changed `CountPlan` schedule) trains every student again on the same robots, the same
demonstrations and the same seed, so each student of the zoo at an earlier commit and its namesake
now differ only in the schedule. Prints, per student, both schedules' epochs, the mean return on
the 24 test robots and the ratio to the experts on their own robots; then, per group of students
whose epochs changed alike, the mean held-out difference (now - before) with a 95 % interval from a
bootstrap over students and test robots (seed-to-seed spread is in it, since each seed is a subset).
Last, the curve's fit y = a n^b (the report's own bootstrap) under each schedule over all C2 counts,
and over the counts from 2 and from 3 up: where a schedule gives small counts more epochs, the fit
over the counts it trains alike says whether the trend needs them.
Run: .venv/bin/python benchmarks/schedule_pairs.py 7e53899 [--plan cpu-quadruped] [--json F]
"""

from __future__ import annotations

import genbot  # noqa: F401  (before numpy: OMP_WAIT_POLICY)

import argparse
import json
import subprocess
from pathlib import Path

import numpy as np

from genbot.host import machine_line
from genbot.study.campaign.experts import expert_return
from genbot.study.campaign.report import bootstrap
from genbot.zoo import store

ROOT = Path(__file__).resolve().parents[1]


def entry_at(commit: str, path: str) -> dict | None:
    """An entry.json as it was at `commit`; None where it did not exist."""
    r = subprocess.run(["git", "show", f"{commit}:{path}"], cwd=ROOT, capture_output=True, text=True)
    return json.loads(r.stdout) if r.returncode == 0 else None


def summary(data: dict, experts: dict[str, float]) -> dict:
    own = [v["mean_return"] for v in data["evaluation"]["train"].values()]
    ceiling = np.mean([experts[r] for r in data["evaluation"]["train"]])
    return {"epochs": data["distill"]["epochs"], "test": {r: v["mean_return"] for r, v in data["evaluation"]["test"].items()},
            "own_ratio": float(np.mean(own) / ceiling)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", help="the commit whose zoo holds the students of the earlier schedule")
    parser.add_argument("--plan", default="cpu-quadruped")
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    zoo = store.default_root()
    folder = zoo / "student" / args.plan
    if not folder.resolve().is_relative_to(ROOT):
        raise SystemExit(f"schedule_pairs: the zoo {zoo} is outside the repository {ROOT}: git holds no earlier version of it")
    experts, pairs, unpaired, same = {}, {}, [], set()
    for path in sorted(folder.glob("*/entry.json")):
        now = json.loads(path.read_text())
        before = entry_at(args.before, str(path.resolve().relative_to(ROOT)))
        if before is None:
            continue
        if (before["robots"], before.get("data_fraction")) != (now["robots"], now.get("data_fraction")):
            unpaired.append(path.parent.name)  # another design's subset under the same name: not a pair
            continue
        for r in now["evaluation"]["train"]:
            experts.setdefault(r, expert_return(store.get(store.expert_id(r), zoo)))
        pairs[path.parent.name] = {"before": summary(before, experts), "now": summary(now, experts)}
        if before["files"] == now["files"]:
            same.add(path.parent.name)
    if not pairs:
        raise SystemExit(f"schedule_pairs: no student of {args.plan} at {args.before} is in the working tree's zoo")
    print(machine_line())
    if unpaired:
        print(f"left out, trained on other robots or data than at {args.before}: {', '.join(unpaired)}")
    print(f"students of {args.plan} at {args.before} (before) and in the working tree (now); test means over "
          f"{len(next(iter(pairs.values()))['now']['test'])} robots")
    for name, p in pairs.items():
        b, n = p["before"], p["now"]
        print(f"  {name:9s} epochs {b['epochs']} -> {n['epochs']}  test {np.mean(list(b['test'].values())):5.2f} -> "
              f"{np.mean(list(n['test'].values())):5.2f}  own/experts {b['own_ratio']:.2f} -> {n['own_ratio']:.2f}")
    rng = np.random.default_rng(0)
    groups: dict[tuple[int, int], list[str]] = {}
    for name, p in pairs.items():
        groups.setdefault((p["before"]["epochs"], p["now"]["epochs"]), []).append(name)
    out = {"machine": machine_line(), "before": args.before, "pairs": pairs, "groups": {}}
    for (eb, en), names in sorted(groups.items()):
        if eb == en:
            kept = [n for n in names if n in same]
            print(f"epochs {eb} in both: {', '.join(names)} ({len(kept)} of {len(names)} the same weights, not trained again)")
            continue
        tests = list(pairs[names[0]]["now"]["test"])
        diff = np.array([[pairs[s]["now"]["test"][r] - pairs[s]["before"]["test"][r] for r in tests] for s in names])
        boots = [diff[rng.integers(0, len(names), len(names))][:, rng.integers(0, len(tests), len(tests))].mean() for _ in range(10_000)]
        lo, hi = np.percentile(boots, [2.5, 97.5])
        per = diff.mean(axis=1)
        out["groups"][f"{eb}->{en}"] = {"students": names, "mean": float(diff.mean()), "ci95": [float(lo), float(hi)],
                                        "per_student": dict(zip(names, map(float, per)))}
        print(f"epochs {eb} -> {en}, {len(names)} students: held-out {diff.mean():+.2f} (95 % interval {lo:+.2f} to {hi:+.2f}, "
              f"bootstrap over students and test robots); {int((per > 0).sum())} of {len(names)} students higher")
    c2 = sorted({int(name[1:3]) for name in pairs if name.startswith("n")})
    out["fits"] = {}
    for side in ("before", "now"):
        by_count: dict[int, list[list[float]]] = {}
        for name, p in pairs.items():
            if name.startswith("n"):
                test = p[side]["test"]
                by_count.setdefault(int(name[1:3]), []).append([test[r] for r in sorted(test)])
        for first in c2[:3]:
            counts = [n for n in c2 if n >= first]
            fit = bootstrap({n: np.array(by_count[n]) for n in counts}, seed=0)
            if fit["b"] is None or fit["b_ci95"] is None:
                print(f"fit {side:6s} over counts {', '.join(map(str, counts))}: no power law fits")
                continue
            epochs = sorted({pairs[name][side]["epochs"] for name in pairs if name.startswith("n") and int(name[1:3]) in counts})
            out["fits"][f"{side} {counts[0]}-{counts[-1]}"] = {k: fit[k] for k in ("a", "b", "b_ci95", "margin", "margin_ci95")}
            print(f"fit {side:6s} over counts {', '.join(map(str, counts))} (epochs {', '.join(map(str, epochs))}): b = {fit['b']:.3f} "
                  f"(95 % {fit['b_ci95'][0]:.3f} to {fit['b_ci95'][1]:.3f}); largest minus smallest {fit['margin']:+.2f} "
                  f"({fit['margin_ci95'][0]:+.2f} to {fit['margin_ci95'][1]:+.2f})")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
