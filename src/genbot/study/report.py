"""Study outputs: per-point table (CSV + JSON), power-law fits with bootstrap CIs, Fig. 4, report.

A curve point is the mean evaluation return over the curve's test robots (spread: their std).
The scaling law fitted per curve is y = a * n^b over the number of training embodiments n (or,
for C8, the number of trajectories per robot), by least squares in log-log space; confidence
intervals come from resampling the test robots with replacement (1000 bootstrap draws).
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from genbot.io import atomic_write_bytes, atomic_write_json, atomic_write_text

CURVE_TITLES = {
    "C1": "humanoid -> humanoid", "C2": "quadruped -> quadruped", "C3": "hexapod -> hexapod",
    "C4": "all -> all", "C5": "humanoid -> all", "C6": "quadruped -> all", "C7": "hexapod -> all",
    "C8": "data scaling (fixed robots) -> all",
}
BOOTSTRAP = 1000


def _x(row: dict[str, Any]) -> float:
    return row["data_fraction"] if row["curve"] == "C8" else row["num_train_robots"]


def fit_power_law(x: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """(a, b) of y = a x^b; None with fewer than two distinct positive points."""
    keep = (x > 0) & (y > 0)
    if len(np.unique(x[keep])) < 2:
        return None
    b, log_a = np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)
    return float(np.exp(log_a)), float(b)


def curves(results: list[dict[str, Any]]) -> dict[str, dict[float, dict[str, float]]]:
    """curve -> x -> {robot: return}."""
    table: dict[str, dict[float, dict[str, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in results:
        if r["curve"] != "OOD":
            table[r["curve"]][_x(r)][r["robot"]] = r["mean_return"]
    return table


def bootstrap_fit(points: dict[float, dict[str, float]], seed: int = 0) -> dict[str, Any]:
    xs = sorted(points)
    robots = sorted(set.intersection(*(set(points[x]) for x in xs))) if xs else []
    if not robots:
        return {"a": None, "b": None}
    matrix = np.array([[points[x][r] for r in robots] for x in xs])  # [X, R]
    x = np.array(xs, dtype=float)
    best = fit_power_law(x, matrix.mean(1))
    if best is None:
        return {"a": None, "b": None}
    rng = np.random.default_rng(seed)
    draws = [fit_power_law(x, matrix[:, rng.integers(0, len(robots), len(robots))].mean(1)) for _ in range(BOOTSTRAP)]
    draws = np.array([d for d in draws if d is not None])
    lo, hi = np.percentile(draws, [2.5, 97.5], axis=0)
    return {"a": best[0], "b": best[1], "a_ci95": [float(lo[0]), float(hi[0])], "b_ci95": [float(lo[1]), float(hi[1])],
            "test_robots": len(robots)}


def figure(table, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("(a) in-class", ("C1", "C2", "C3")), ("(b) cross-class", ("C4", "C5", "C6", "C7")), ("(c) data scaling", ("C8",))]
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.5))
    for ax, (title, names) in zip(axes, panels):
        for name in names:
            if name not in table:
                continue
            xs = sorted(table[name])
            means = [np.mean(list(table[name][x].values())) for x in xs]
            stds = [np.std(list(table[name][x].values())) for x in xs]
            ax.errorbar(xs, means, yerr=stds, marker="o", capsize=3, label=f"{name}: {CURVE_TITLES[name]}")
        ax.set_title(title)
        ax.set_xlabel("trajectory fraction per robot" if names == ("C8",) else "number of training embodiments")
        ax.set_ylabel("mean test return")
        if ax.get_legend_handles_labels()[0]:  # a panel whose curves have no points yet has nothing to name
            ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def write_outputs(results: list[dict[str, Any]], plan, out: Path) -> dict[str, Any]:
    table = curves(results)
    points = []
    for name, by_x in sorted(table.items()):
        for x, by_robot in sorted(by_x.items()):
            values = np.array(list(by_robot.values()))
            points.append({"curve": name, "x": x, "mean_return": float(values.mean()), "std_return": float(values.std()),
                           "test_robots": len(values)})
    fits = {name: bootstrap_fit(by_x, plan.seed) for name, by_x in sorted(table.items())}
    ood: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        if r["curve"] == "OOD":
            ood[r["robot"].split("/")[0]][r["knee_scale"]].append(r["mean_return"])
    ood_table = {c: {str(s): float(np.mean(v)) for s, v in sorted(d.items(), reverse=True)} for c, d in ood.items()}
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=["curve", "x", "mean_return", "std_return", "test_robots"])
    writer.writeheader()
    writer.writerows(points)
    atomic_write_text(out / "points.csv", buffer.getvalue())
    summary = {"plan": plan.name, "points": points, "fits": fits, "ood": ood_table, "evaluations": results}
    atomic_write_json(out / "results.json", summary)
    figure(table, out / "scaling.png")
    lines = [f"# Embodiment scaling study: plan `{plan.name}`", "", "![scaling curves](scaling.png)", "",
             "| curve | x | mean test return | std | test robots |", "|---|---|---|---|---|"]
    lines += [f"| {p['curve']} {CURVE_TITLES[p['curve']]} | {p['x']:g} | {p['mean_return']:.2f} | {p['std_return']:.2f} | {p['test_robots']} |" for p in points]
    lines += ["", "Power-law fits y = a n^b (95 % bootstrap intervals over test robots):", "", "| curve | a | b |", "|---|---|---|"]
    for name, f in fits.items():
        if f["a"] is None:
            lines.append(f"| {name} | - | - |")
        else:
            lines.append(f"| {name} | {f['a']:.2f} [{f['a_ci95'][0]:.2f}, {f['a_ci95'][1]:.2f}] | {f['b']:.3f} [{f['b_ci95'][0]:.3f}, {f['b_ci95'][1]:.3f}] |")
    if ood_table:
        scales = sorted({s for d in ood_table.values() for s in d}, key=float, reverse=True)
        lines += ["", "Out-of-distribution knee ranges (App. D, Table 9): mean return by knee-range scale", "",
                  "| class | " + " | ".join(scales) + " |", "|---|" + "---|" * len(scales)]
        lines += [f"| {c} | " + " | ".join(f"{d.get(s, float('nan')):.1f}" for s in scales) + " |" for c, d in ood_table.items()]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return summary
