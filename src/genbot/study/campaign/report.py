"""The count study's outputs: `points.csv`, `results.json`, `scaling.png` and `report.md`.

A point is a count n of training robots: the mean over its students (one per seed, each a
different subset) of the student's mean return over the test robots. The law y = a n^b is fitted
in log-log space; its 95 % intervals come from 1000 bootstrap draws that resample the test robots
and, within each count, the seeds. The verdict reads b's interval: above zero "rises", below
"falls", within +-0.1 of zero "flat", otherwise "inconclusive"; fewer than three counts is
"inconclusive" whatever b is.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, Callable

import numpy as np

from genbot.generate.variants import parse_id
from genbot.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from genbot.study.plan import TARGETS
from genbot.study.report import fit_power_law

BOOTSTRAP = 1000
FLAT = 0.1
UNWALKED = 2.0
"""A test robot on which every C2 student scores below this (of 60) is one no student walks."""
MIN_POINTS = 3
"""Counts on the curve a trend needs: fewer give no verdict and no measured exponent target."""


def _robot_traits(rid: str) -> dict[str, Any]:
    v = parse_id(rid)
    return {"knees": v.knees, "limit": v.joint_limit.name, "geometry": v.geometry.name}


def _mean_test(entry, tests: list[str]) -> np.ndarray:
    return np.array([entry.data["evaluation"]["test"][t]["mean_return"] for t in tests])


def bootstrap(matrices: dict[int, np.ndarray], seed: int) -> dict[str, Any]:
    """Fit and intervals over counts; `matrices[n]` is [seeds, test robots]."""
    counts = sorted(matrices)
    x = np.array(counts, dtype=float)
    y = np.array([matrices[n].mean() for n in counts])
    out: dict[str, Any] = {"a": None, "b": None, "a_ci95": None, "b_ci95": None, "margin": None, "margin_ci95": None}
    if counts and counts[-1] > counts[0]:
        out["margin"] = float(y[-1] - y[0])
    best = fit_power_law(x, y)
    if best is not None:
        out["a"], out["b"] = best
    rng = np.random.default_rng(seed)
    robots = matrices[counts[0]].shape[1] if counts else 0
    fits, margins = [], []
    for _ in range(BOOTSTRAP if counts else 0):
        r = rng.integers(0, robots, robots)
        ys = np.array([m[rng.integers(0, len(m), len(m))][:, r].mean() for m in (matrices[n] for n in counts)])
        margins.append(ys[-1] - ys[0])
        fit = fit_power_law(x, ys)
        if fit is not None:
            fits.append(fit)
    if fits and best is not None:
        lo, hi = np.percentile(np.array(fits), [2.5, 97.5], axis=0)
        out["a_ci95"], out["b_ci95"] = [float(lo[0]), float(hi[0])], [float(lo[1]), float(hi[1])]
    if out["margin"] is not None:
        out["margin_ci95"] = [float(v) for v in np.percentile(margins, [2.5, 97.5])]
    return out


def _trend(fit: dict[str, Any], points: int) -> bool:
    """Whether b says anything: at least MIN_POINTS counts and an interval for it (the verdict's and
    the exponent target's one rule)."""
    return points >= MIN_POINTS and fit["b_ci95"] is not None


def verdict(fit: dict[str, Any], counts: list[int], passed: int) -> str:
    if not _trend(fit, len(counts)):
        return (f"inconclusive: {len(counts)} point(s) on the curve (counts {', '.join(map(str, counts)) or 'none'}) from "
                f"{passed} passed experts; a trend needs at least {MIN_POINTS}")
    lo, hi = fit["b_ci95"]
    if lo > 0:
        return f"rises: b = {fit['b']:.3f}, 95 % interval [{lo:.3f}, {hi:.3f}] excludes zero"
    if hi < 0:
        return f"falls: b = {fit['b']:.3f}, 95 % interval [{lo:.3f}, {hi:.3f}] lies below zero"
    if max(abs(lo), abs(hi)) < FLAT:
        return f"flat: b = {fit['b']:.3f}, 95 % interval [{lo:.3f}, {hi:.3f}] within +-{FLAT:g} of zero"
    return f"inconclusive: b = {fit['b']:.3f}, 95 % interval [{lo:.3f}, {hi:.3f}] includes zero"


def _hours(seconds: float | None) -> float | None:
    return None if seconds is None else seconds / 3600


def _compute_line(summary: dict[str, Any]) -> str:
    """What the zoo's results cost to train, as their entries record it: each run's own wall clock on
    the machine its manifest names (two runs side by side on one machine count twice); students
    distilled before the distillation recorded its time are left out."""
    experts = [e["train_hours"] for e in summary["experts"] if e["train_hours"] is not None]
    students = [r["distill_hours"] for r in summary["students"] if r["distill_hours"] is not None]
    line = f"- Compute, as the manifests record it: the {len(experts)} experts trained for {sum(experts):.1f} run-hours in all"
    line += f" ({min(experts):.1f}-{max(experts):.1f} h each)" if experts else ""
    if students:
        line += f"; {len(students)} of the {len(summary['students'])} students distilled for {sum(students) * 60:.0f} min in all"
    return line + "."


def _precision(segments: dict[str, str] | None) -> str:
    """A run's precision stretches (`experts.train.precision_segments`) in words: "float32, bf16 from 1000"."""
    if not segments:
        return "not recorded"
    first, *rest = segments.items()
    return ", ".join([first[1] if first[0] == "0" else f"{first[1]} from {first[0]}", *(f"{v} from {k}" for k, v in rest)])


def _seed0_test_means(rows: list[dict[str, Any]]) -> dict[int, float]:
    """Test mean of each count's seed-0 C2 student: C8's twin (the same robots, all their data)."""
    return {r["count"]: r["test_mean"] for r in rows if r["curve"] == "C2" and r["seed"] == 0}


def summarize(plan, experts, passed, beyond, students, entries, base) -> dict[str, Any]:
    tests = plan.robot_ids(plan.test)
    expert_rows = [{"robot": r, **_robot_traits(r), "id": e.id, "mean_return": e.data["evaluation"]["mean_return"],
                    "stderr": e.data["evaluation"]["stderr"], "fall_fraction": e.data["evaluation"]["fall_fraction"],
                    "iterations": e.data["iterations"], "train_hours": _hours(e.data.get("train_seconds")),
                    "precision": e.data["config"].get("precision"), "final_curriculum": e.data.get("final_curriculum"),
                    "passed": plan.passes(e.data["evaluation"]["mean_return"]), "in_pool": r in passed,
                    "second_chance_to_come": plan.second_chance_to_come(e.data["evaluation"]["mean_return"], e.data["iterations"])}
                   for r, e in experts.items()]
    expert_return = {row["robot"]: row["mean_return"] for row in expert_rows}
    rows, matrices, data_curve = [], {}, {}
    for s in students:
        entry = entries.get(s.name)
        if entry is None:
            continue
        test = _mean_test(entry, tests)
        own = np.array([entry.data["evaluation"]["train"][r]["mean_return"] for r in s.robots])
        ceiling = float(np.mean([expert_return[r] for r in s.robots]))
        rows.append({"curve": s.curve, "count": s.count, "seed": s.seed, "student": entry.id, "data_fraction": s.data_fraction,
                     "robots": list(s.robots), "test_mean": float(test.mean()), "test_std": float(test.std()),
                     "own_mean": float(own.mean()), "own_experts_mean": ceiling, "own_ratio": float(own.mean() / ceiling),
                     "epochs": entry.data.get("distill", {}).get("epochs"),
                     "distill_hours": _hours(entry.data.get("distill", {}).get("train_seconds"))})
        if s.curve == "C2":
            matrices.setdefault(s.count, []).append(test)
        else:
            data_curve[s.count] = float(test.mean())
    matrices = {n: np.array(v) for n, v in sorted(matrices.items())}
    seed0 = _seed0_test_means(rows)
    if data_curve and 1 in seed0:  # one robot with all its data (seed 0's, C8's robot) is C8's first point as well
        data_curve[1] = seed0[1]
    data_curve = dict(sorted(data_curve.items()))
    points = [{"count": n, "seeds": len(m), "mean_return": float(m.mean()), "seed_std": float(m.mean(1).std()),
               "per_seed": [float(v) for v in m.mean(1)], "per_robot": [float(v) for v in m.mean(0)]} for n, m in matrices.items()]
    fit = bootstrap(matrices, plan.seed)
    counts = list(matrices)
    ceiling = float(np.mean([expert_return[r] for r in passed])) if passed else None
    largest = counts[-1] if counts else None
    per_robot = []
    for i, t in enumerate(tests):
        row = {"robot": t, **_robot_traits(t), "zero_action": base["test"][t]["mean_return"] if base else None}
        if largest is not None:
            row[f"n{largest}"] = float(matrices[largest][:, i].mean())
            row[f"n{counts[0]}"] = float(matrices[counts[0]][:, i].mean())
            falls = [entries[s.name].data["evaluation"]["test"][t]["fall_fraction"] for s in students
                     if s.curve == "C2" and s.count == largest and s.name in entries]
            row[f"n{largest}_fall_fraction"] = float(np.mean(falls))
        row["best_student"] = float(max(m[:, i].max() for m in matrices.values())) if matrices else None
        per_robot.append(row)
    zero = float(np.mean([base["test"][t]["mean_return"] for t in tests])) if base else None
    own = [r["own_ratio"] for r in rows if r["curve"] == "C2"]
    traits = [_robot_traits(r) for r in passed]
    gate_passed = sum(e["passed"] for e in expert_rows)
    summary = {
        "plan": plan.to_dict(), "experts": expert_rows, "beyond_prefix": beyond,
        "gate": {"threshold": plan.gate, "trained": len(experts), "passed": gate_passed,
                 "pass_rate": gate_passed / len(experts) if experts else None, "pool": len(passed),
                 "to_come": sum(e["second_chance_to_come"] for e in expert_rows)},
        "expert_ceiling": ceiling, "zero_action": zero, "points": points, "data_curve": data_curve, "students": rows,
        "own_robot_ratio": float(np.mean(own)) if own else None, "fit": fit, "verdict": verdict(fit, counts, len(passed)),
        "largest_over_ceiling": float(matrices[largest].mean() / ceiling) if largest and ceiling else None,
        "per_robot": per_robot, "by_trait": by_trait(per_robot, traits), "shown_knees": shown_knees(students, entries, tests),
        "protocol": base["protocol"] if base else None,
    }
    summary["targets"] = targets(summary, plan.targets)
    return summary


def targets(summary: dict[str, Any], floors: dict[str, float]) -> list[dict[str, Any]]:
    """Each of the plan's floors (`CountPlan.targets`) against the figure it names: measured (None
    where the zoo cannot give it yet) and whether it holds."""
    fit = summary["fit"]
    measured = {"pass_rate": summary["gate"]["pass_rate"], "own_robot_ratio": summary["own_robot_ratio"],
                "largest_over_ceiling": summary["largest_over_ceiling"],
                "margin_low": fit["margin_ci95"][0] if fit["margin_ci95"] else None, "b_low": fit["b_ci95"][0] if _trend(fit, len(summary["points"])) else None}
    largest = summary["points"][-1]["count"] if summary["points"] else None
    rows = []
    for name, floor in floors.items():
        meaning, comparison = TARGETS[name]
        what = meaning + (f" ({largest} training robots)" if name == "largest_over_ceiling" and largest else "")
        value = measured[name]
        holds = value is not None and (value > floor if comparison == "above" else value >= floor)
        rows.append({"target": name, "what": what, "comparison": comparison, "floor": floor, "measured": value, "holds": holds})
    return rows


def _span(values: list[float]) -> str:
    return f"{min(values):.2f}" if min(values) == max(values) else f"{min(values):.2f}-{max(values):.2f}"


def gate_by_knees(experts: list[dict[str, Any]]) -> str:
    """The gate's passes per knee count, and the curriculum the passed and the failed experts ended
    training at: the gate evaluates at c = 1, so an expert whose curriculum has not climbed there
    was never trained on the full randomisation it is judged under."""
    knees = sorted({e["knees"] for e in experts})
    line = " Passed of trained by knee count: " + ", ".join(
        f"{k}: {sum(e['passed'] for e in experts if e['knees'] == k)} of {sum(e['knees'] == k for e in experts)}" for k in knees) + "."
    ended = {ok: [e["final_curriculum"] for e in experts if e["passed"] is ok and e["final_curriculum"] is not None] for ok in (True, False)}
    if ended[True] and ended[False]:
        line += (f" Their training curriculum ended at c = {_span(ended[True])} for those that passed and "
                 f"{_span(ended[False])} for those below the gate (it evaluates at c = 1).")
    return line


def _to_come(gate: dict[str, Any]) -> str:
    """The pass rate's caveat: below-gate experts whose second chance is still to come count as
    not passed until it has run."""
    n = gate["to_come"]
    return f"; {n} below it with {'its' if n == 1 else 'their'} second chance to come" if n else ""


def _in_curve(expert: dict[str, Any]) -> str:
    if expert["in_pool"]:
        return "yes"
    if expert["passed"]:
        return "no (beyond the pool)"
    return "no (below the gate; second chance to come)" if expert["second_chance_to_come"] else "no (below the gate)"


def _pool_name(gate: dict[str, Any]) -> str | None:
    """How the report names the experts a curve trains on where they are fewer than the passed ones
    (a `--max-pool` run), else None."""
    return None if gate["pool"] == gate["passed"] else f"the {gate['pool']} in the pool"


def diagnosis(summary: dict[str, Any]) -> list[str]:
    """What the measurements say about the causes the issue names for an unclear curve: expert
    quality, evaluation noise, test robots that no student walks, data volume on the same robots
    (a C8 student against the C2 student of its robots), knee counts shown in training or not, and
    traits the pool lacks."""
    gate, points, out = summary["gate"], summary["points"], []
    if gate["trained"]:
        pool = _pool_name(gate) or "the passed experts"
        out.append(f"Expert quality: {gate['passed']} of {gate['trained']} experts passed the gate of {gate['threshold']:g}/60"
                   f"{_to_come(gate)}; "
                   f"{pool} average {_f(summary['expert_ceiling'])} on their own robots.{gate_by_knees(summary['experts'])}")
    spread = [p["seed_std"] for p in points if p["seeds"] > 1]
    steps = [b["mean_return"] - a["mean_return"] for a, b in zip(points, points[1:])]
    if spread and steps:
        out.append(f"Evaluation noise: the sd over seeds is {_span(spread)} against steps of "
                   f"{', '.join(f'{v:+.2f}' for v in steps)} between successive counts.")
    rows = [r for r in summary["per_robot"] if r.get("best_student") is not None]
    unwalked = [r["robot"] for r in rows if r["best_student"] < UNWALKED]
    if rows:
        out.append(f"Test robots no student walks (every C2 student below {UNWALKED:g}/60): {len(unwalked)} of {len(rows)}"
                   + (f" ({', '.join(unwalked)})." if unwalked else "."))
    full = {tuple(r["robots"]): r for r in summary["students"] if r["curve"] == "C2"}
    pairs = [(r, full[tuple(r["robots"])]) for r in summary["students"] if r["curve"] == "C8" and tuple(r["robots"]) in full]
    if pairs:
        out.append("Data volume on the same robots: " + "; ".join(
            f"{a['count']} robots with {a['data_fraction']:.3g} of the data each (C8{_epochs_if(a, b)}) {_f(a['test_mean'])} "
            f"against {_f(b['test_mean'])} with all of it ({b['student']}{_epochs_if(b, a)})"
            for a, b in pairs) + ".")
    epochs: dict[tuple[str, int], set[Any]] = {}
    for r in summary["students"]:
        epochs.setdefault((r["curve"], r["count"]), set()).add(r["epochs"])
    if len(set().union(*epochs.values()) - {None}) > 1:  # a schedule that varies with the count is part of what the curve compares
        out.append("Distillation epochs by student group (they differ, so training length varies along the curve): " + "; ".join(
            f"{curve} at {count} robot{'' if count == 1 else 's'}: {', '.join(_f(e, 0) for e in sorted(v, key=lambda e: e or 0))}"
            for (curve, count), v in sorted(epochs.items())) + ".")
    compared = [r for r in summary.get("shown_knees", []) if r["difference"] is not None]
    if compared:
        out.append("Knee counts shown in training: within a count, a test robot whose knee count a training robot shares scores "
                   + ", ".join(f"{r['difference']:+.2f} ({r['knees']} knee{'' if r['knees'] == 1 else 's'})" for r in compared)
                   + " against one whose count none has.")
    unseen = [g for g in summary.get("by_trait", []) if g["passed_experts"] == 0]
    if unseen and points:
        key = f"n{points[-1]['count']}"
        out.append("Traits no passed expert has: " + "; ".join(f"{g['trait']} {g['value']} ({_robots(g['test_robots'])}, "
                                                                f"{_f(g.get(key))} at {points[-1]['count']} robots)" for g in unseen) + ".")
    return out


def _epochs_if(row: dict[str, Any], other: dict[str, Any]) -> str:
    """", N epochs" where two compared students trained for different epochs, else nothing."""
    return f", {_f(row['epochs'], 0)} epochs" if row["epochs"] != other["epochs"] else ""


def _robots(n: int) -> str:
    return f"{n} test robot{'' if n == 1 else 's'}"


def _count_keys(row: dict[str, Any]) -> list[str]:
    """A per-robot row's columns of student returns per count (`n3`, `n1`), not their fall fractions."""
    return [k for k in row if k.startswith("n") and not k.endswith("fraction")]


def _limited(traits: dict[str, Any]) -> str:
    return "none" if traits["limit"] == "none" else "limited"


def by_trait(per_robot: list[dict[str, Any]], passed_traits: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Test returns grouped by knee count and by whether a knee is limited, beside how many passed
    experts share the trait: a group the training pool never shows is where a student is extrapolating."""
    keys = ["zero_action", *_count_keys(per_robot[0])] if per_robot else []
    groups = []
    for trait, value_of in (("knees", lambda t: t["knees"]), ("knee limit", _limited)):
        for value in sorted({value_of(r) for r in per_robot}, key=str):
            members = [r for r in per_robot if value_of(r) == value]
            row = {"trait": trait, "value": value, "test_robots": len(members),
                   "passed_experts": sum(value_of(t) == value for t in passed_traits)}
            row.update({k: (float(np.mean([r[k] for r in members])) if members[0][k] is not None else None) for k in keys})
            groups.append(row)
    return groups


def shown_knees(students, entries, tests: list[str]) -> list[dict[str, Any]]:
    """The C2 students' test returns by the test robot's knee count, split by whether a training
    robot had that count: how far a student carries a morphology it was shown against one it never
    saw. Students with more robots are shown more counts, so the pooled means mix in the count's
    own effect; `difference` compares the two within each count that has both and averages over
    those counts."""
    pairs: dict[int, dict[int, dict[bool, list[float]]]] = {}
    for s in students:
        if s.curve != "C2" or s.name not in entries:
            continue
        shown = {_robot_traits(r)["knees"] for r in s.robots}
        test = entries[s.name].data["evaluation"]["test"]
        for t in tests:
            knees = _robot_traits(t)["knees"]
            pairs.setdefault(knees, {}).setdefault(s.count, {True: [], False: []})[knees in shown].append(test[t]["mean_return"])
    rows = []
    for knees, by_count in sorted(pairs.items()):
        pooled = {flag: [v for split in by_count.values() for v in split[flag]] for flag in (True, False)}
        within = [np.mean(split[True]) - np.mean(split[False]) for split in by_count.values() if split[True] and split[False]]
        rows.append({"knees": knees, "shown_pairs": len(pooled[True]), "shown": float(np.mean(pooled[True])) if pooled[True] else None,
                     "unshown_pairs": len(pooled[False]), "unshown": float(np.mean(pooled[False])) if pooled[False] else None,
                     "difference": float(np.mean(within)) if within else None, "counts_compared": len(within)})
    return rows


def figure(summary: dict[str, Any], path: Path) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5))
    jitter = np.random.default_rng(0)
    for i, p in enumerate(summary["points"]):  # each test robot (mean over seeds), faint, behind the means
        ax.scatter(p["count"] * np.exp(jitter.uniform(-0.08, 0.08, len(p["per_robot"]))), p["per_robot"], color="gray", alpha=0.2, s=8,
                   label="each test robot (mean over seeds)" if i == 0 else None)
    for row in summary["students"]:
        if row["curve"] == "C2":
            ax.scatter([row["count"]], [row["test_mean"]], color="tab:blue", alpha=0.4, s=18)
    counts = [p["count"] for p in summary["points"]]
    if counts:
        means = [p["mean_return"] for p in summary["points"]]
        ax.errorbar(counts, means, yerr=[p["seed_std"] for p in summary["points"]], marker="o", capsize=3, color="tab:blue",
                    label="students (mean over seeds; dots: each seed)")
        fit = summary["fit"]
        if fit["b"] is not None:
            xs = np.geomspace(min(counts), max(counts), 50)
            ax.plot(xs, fit["a"] * xs ** fit["b"], "--", color="tab:blue", alpha=0.7, label=f"fit a n^b, b = {fit['b']:.3f}")
    for value, style, label in ((summary["zero_action"], ":", "zero action"), (summary["expert_ceiling"], "-.", "experts on own robots")):
        if value is not None:
            ax.axhline(value, linestyle=style, color="gray", label=f"{label} ({value:.1f})")
    for axis in (ax, bx):
        axis.set_xscale("log")
        axis.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xticks(counts or [1])
    ax.set_xlabel("training robots (log scale)")
    ax.set_ylabel("mean return on the test robots (of 60)")
    ax.set_title(f"C2 quadruped -> quadruped ({len(summary['per_robot'])} test robots)")
    ax.legend(fontsize=8)
    data = summary["data_curve"]
    if data:
        ns = sorted(int(n) for n in data)
        full = _seed0_test_means(summary["students"])
        bx.plot(ns, [data[n] for n in ns], "o-", label="one robot's data shared by n robots (C8)")
        bx.plot([n for n in ns if n in full], [full[n] for n in ns if n in full], "s--", label="n robots, all their data (C2, seed 0)")
        bx.set_xticks(ns)
        bx.legend(fontsize=8)
    bx.set_xlabel("training robots (log scale)")
    bx.set_title("robot diversity at fixed data volume")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def _f(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _targets_table(rows: list[dict[str, Any]]) -> list[str]:
    if not rows:
        return []
    lines = ["## Targets", "", "| figure | target | measured | holds |", "|---|---|---|---|"]
    lines += [f"| {r['what']} | {r['comparison']} {r['floor']:g} | {_f(r['measured'], 3 if r['target'] == 'b_low' else 2)} | "
              f"{'yes' if r['holds'] else 'no' if r['measured'] is not None else 'not yet measured'} |" for r in rows]
    return [*lines, ""]


def markdown(summary: dict[str, Any]) -> str:
    plan, gate, fit = summary["plan"], summary["gate"], summary["fit"]
    causes = diagnosis(summary)
    pool = f"{_pool_name(gate)}:" if _pool_name(gate) else "their"
    lines = [f"# Embodiment scaling, measured: plan `{plan['name']}`", "",
             f"**Verdict: {summary['verdict']}.**", "", "![scaling](scaling.png)", "",
             f"- Experts: {gate['trained']} trained of the plan's {len(plan['train'])}"
             + (f" in its order ({len(summary['beyond_prefix'])} more after the first missing one, unused)" if summary["beyond_prefix"] else "")
             + f", {gate['passed']} at or above the gate "
             f"of {gate['threshold']:g}/60 (pass rate {_f(gate['pass_rate'])}{_to_come(gate)}); {pool} mean on their own robots (the ceiling) "
             f"{_f(summary['expert_ceiling'])}.",
             _compute_line(summary),
             f"- Zero action (nominal pose) on the {len(plan['test'])} test robots: {_f(summary['zero_action'])}.",
             f"- Students on their own training robots keep {_f(summary['own_robot_ratio'])}x of their experts (mean over C2 students).",
             f"- The largest student on the test robots: {_f(summary['largest_over_ceiling'])}x the experts' ceiling.",
             f"- Largest minus smallest count on the test robots: {_f(fit['margin'])}"
             + (f" (95 % interval [{fit['margin_ci95'][0]:.2f}, {fit['margin_ci95'][1]:.2f}])" if fit["margin_ci95"] else ""),
             f"- Fit y = a n^b: a = {_f(fit['a'])}, b = {_f(fit['b'], 3)}"
             + (f", b's 95 % interval [{fit['b_ci95'][0]:.3f}, {fit['b_ci95'][1]:.3f}]" if fit["b_ci95"] else "")
             + f" ({BOOTSTRAP} bootstrap draws over test robots and seeds).",
             "", f"Protocol: {summary['protocol']}." if summary["protocol"] else "", "",
             *_targets_table(summary["targets"]),
             *(["## Reading the result", "", *[f"- {line}" for line in causes], ""] if causes else []),
             "## The curve (C2)", "", "| robots | seeds | mean test return | sd over seeds | per seed |", "|---|---|---|---|---|"]
    lines += [f"| {p['count']} | {p['seeds']} | {p['mean_return']:.2f} | {p['seed_std']:.2f} | {', '.join(f'{v:.2f}' for v in p['per_seed'])} |"
              for p in summary["points"]]
    if summary["data_curve"]:
        lines += ["", "## Robot diversity at fixed data (C8)", "",
                  f"One robot's demonstrations ({plan['collect_steps']} x {plan['collect_envs']} samples) shared by n robots.", "",
                  "| robots | mean test return |", "|---|---|"]
        lines += [f"| {n} | {v:.2f} |" for n, v in sorted(summary["data_curve"].items())]
    if summary.get("clips") and "error" in summary["clips"][0]:
        lines += ["", f"Clips: {summary['clips'][0]['error']}."]
    elif summary.get("clips"):
        lines += ["", "## The largest student on its best and worst test robots, and on robots it never saw (commanded 0.5 m/s forward, no randomisation)"]
        for c in summary["clips"]:
            lines += ["", f"![{c['robot']}]({c['file']})", "",
                      f"{c['label']}: **{c['robot']}**, {c['mean_return']:.2f} of 60 under the protocol (`{c['student']}`)"]
    lines += ["", "## Students", "", "| student | curve | robots | data | epochs | test mean | own robots | own experts | ratio |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| `{r['student']}` | {r['curve']} | {r['count']} | {r['data_fraction']:.3g} | {_f(r['epochs'], 0)} | {r['test_mean']:.2f} | {r['own_mean']:.2f} | "
              f"{r['own_experts_mean']:.2f} | {r['own_ratio']:.2f} |" for r in summary["students"]]
    lines += ["", "## Experts (the gate)", "",
              "| robot | knees | knee limit | geometry | iterations | precision | training h | curriculum reached | return | s.e. | fell | in the curve |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {e['robot']} | {e['knees']} | {e['limit']} | {e['geometry']} | {e['iterations']} | {_precision(e['precision'])} | "
              f"{_f(e['train_hours'], 1)} | {_f(e['final_curriculum'])} | {e['mean_return']:.2f} | "
              f"{e['stderr']:.2f} | {e['fall_fraction']:.0%} | {_in_curve(e)} |" for e in summary["experts"]]
    if summary["beyond_prefix"]:
        lines += ["", f"In the zoo but after the first missing expert of the plan's order (unused): {', '.join(summary['beyond_prefix'])}."]
    keys = _count_keys(summary["per_robot"][0]) if summary["per_robot"] else []
    lines += ["", "## Test robots", "", "| robot | knees | knee limit | geometry | zero action | " + " | ".join(keys) + " |",
              "|---|---|---|---|---|" + "---|" * len(keys)]
    lines += [f"| {r['robot']} | {r['knees']} | {r['limit']} | {r['geometry']} | {_f(r['zero_action'])} | "
              + " | ".join(_f(r[k]) for k in keys) + " |" for r in summary["per_robot"]]
    groups = summary.get("by_trait") or []
    if groups:
        gkeys = ["zero_action", *_count_keys(groups[0])]
        lines += ["", "## Test robots by trait", "",
                  "Mean test return over the test robots that share a trait, beside how many passed experts (the training pool) share it.", "",
                  "| trait | value | test robots | passed experts | " + " | ".join(k.replace("_", " ") for k in gkeys) + " |",
                  "|---|---|---|---|" + "---|" * len(gkeys)]
        lines += [f"| {g['trait']} | {g['value']} | {g['test_robots']} | {g['passed_experts']} | " + " | ".join(_f(g[k]) for k in gkeys) + " |"
                  for g in groups]
    if summary.get("shown_knees"):
        lines += ["", "## Knee counts shown in training", "",
                  "Every C2 student's return on each test robot, split by whether one of the student's training robots has the test "
                  "robot's knee count. The last column compares the two within each count of robots that has both, then averages.", "",
                  "| knees | shown: mean (student-robot pairs) | not shown: mean (pairs) | shown - not shown, within a count (counts) |",
                  "|---|---|---|---|"]
        lines += [f"| {r['knees']} | {_f(r['shown'])} ({r['shown_pairs']}) | {_f(r['unshown'])} ({r['unshown_pairs']}) | "
                  f"{'-' if r['difference'] is None else format(r['difference'], '+.2f')} ({r['counts_compared']}) |"
                  for r in summary["shown_knees"]]
    return "\n".join(lines) + "\n"


def write_outputs(plan, out: Path, experts, passed, beyond, students, entries, base,
                  clips: Callable[[dict[str, Any]], list[dict[str, Any]]] | None = None) -> dict[str, Any]:
    """`clips(summary)` renders the report's GIFs (the runner passes it; it needs the students)."""
    summary = summarize(plan, experts, passed, beyond, students, entries, base)
    summary["clips"] = clips(summary) if clips else []
    buffer = io.StringIO()
    fields = ["curve", "count", "seed", "student", "data_fraction", "epochs", "test_mean", "test_std", "own_mean", "own_experts_mean", "own_ratio"]
    writer = csv.DictWriter(buffer, fieldnames=fields, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(summary["students"])
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "points.csv", buffer.getvalue())
    atomic_write_json(out / "results.json", summary)
    figure(summary, out / "scaling.png")
    atomic_write_text(out / "report.md", markdown(summary))
    return summary
