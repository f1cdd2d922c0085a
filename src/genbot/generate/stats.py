"""Dataset statistics of a generated GenBot-1K folder (paper Fig. 3) and a summary table."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from genbot.generate.dataset import load_index, load_robot_meta
from genbot.generate.tables import CLASSES
from genbot.io import atomic_write_bytes

COLORS = {"humanoid": "tab:red", "quadruped": "tab:blue", "hexapod": "tab:green"}


def collect(out: Path) -> dict[str, list[dict[str, Any]]]:
    index = load_index(out)
    metas: dict[str, list[dict[str, Any]]] = {c: [] for c in CLASSES}
    for row in index["robots"]:
        metas[row["class"]].append(load_robot_meta(out, row["id"]))
    return metas


def knee_ranges(meta: dict[str, Any]) -> list[float]:
    """Range (rad) of every first knee after the software limit scale."""
    return [
        hi - lo
        for name, lo, hi in zip(meta["joint_names"], meta["soft_lower"], meta["soft_upper"])
        if name.endswith("_knee_joint")
    ]


def summary(metas: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    rows = []
    for c, ms in metas.items():
        if not ms:
            continue
        height = [m["dimensions"][2] for m in ms]
        mass = [m["total_mass"] for m in ms]
        rows.append(
            {
                "class": c,
                "robots": len(ms),
                "train": sum(m["split"] == "train" for m in ms),
                "test": sum(m["split"] == "test" for m in ms),
                "joints": dict(sorted(Counter(m["num_joints"] for m in ms).items())),
                "height_m": (min(height), max(height)),
                "mass_kg": (min(mass), max(mass)),
                "spawn_m": (min(m["spawn_height"] for m in ms), max(m["spawn_height"] for m in ms)),
                "sagged": sum(m["checks"]["sagged"] for m in ms),
            }
        )
    return rows


def draw(metas: dict[str, list[dict[str, Any]]], path: Path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(18, 4.2))
    present = [c for c in CLASSES if metas[c]]
    ax = axes[0]
    for c in present:
        dims = np.array([m["dimensions"] for m in metas[c]])
        ax.scatter(dims[:, 0], dims[:, 2], s=10, alpha=0.6, color=COLORS[c], label=c)
    ax.set(xlabel="length (m)", ylabel="height (m)", title="(a) geometry: robot size at nominal pose")
    ax.legend()

    ax = axes[1]
    joints = sorted({m["num_joints"] for c in present for m in metas[c]})
    width = 0.8 / max(1, len(present))
    for k, c in enumerate(present):
        counts = Counter(m["num_joints"] for m in metas[c])
        ax.bar(np.arange(len(joints)) + k * width, [counts.get(j, 0) for j in joints], width, color=COLORS[c], label=c)
    ax.set_xticks(np.arange(len(joints)) + width * (len(present) - 1) / 2, [str(j) for j in joints])
    ax.set(xlabel="actuated joints", ylabel="robots", title="(b) topology: joint count")

    ax = axes[2]
    for k, c in enumerate(present):
        counts = Counter(m["knees_per_leg"] for m in metas[c])
        ax.bar(np.arange(4) + k * width, [counts.get(n, 0) for n in range(4)], width, color=COLORS[c], label=c)
    ax.set_xticks(np.arange(4) + width * (len(present) - 1) / 2, ["0", "1", "2", "3"])
    ax.set(xlabel="knee joints per leg", ylabel="robots", title="(c) topology: knees per leg")

    ax = axes[3]
    bins = np.linspace(0, 3.2, 33)
    for c in present:
        values = [r for m in metas[c] for r in knee_ranges(m)]
        ax.hist(values, bins=bins, alpha=0.55, color=COLORS[c], label=c)
    ax.set(xlabel="first-knee range after limit scaling (rad)", ylabel="knee joints", title="(d) kinematics: knee range")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
