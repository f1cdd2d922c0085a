"""Benchmark: a distillation step on a mixed batch against the number of robots in it, for two
source trees side by side (issue 26: mixed batches as fast as per-robot ones).

One optimizer step (forward, masked MSE, backward, fused AdamW) of the `cpu` and the paper-size
URMA on a batch of 512 rows split over R robots, as the study's mixed batches are: segment sizes
drawn multinomially, joint counts in the proportions of the cpu-quadruped pool's first 25 passed
experts (8: 1, 12: 9, 16: 9, 20: 6), random values (the time does not depend on them). R = 1 is the
per-robot batch of the same size, the baseline each count is printed against. Each source tree
(`--src`, a `src` folder; the default is this checkout's, and a second one such as a worktree of
an earlier commit gives the before/after) runs in its own process on one torch thread; the trees
alternate over `--rounds` rounds and the medians are printed, with the ratio of each tree to the
first at every count.
Run: .venv/bin/python benchmarks/segments.py [--src OLD/src --src src] [--rounds 3] [--counts 1 6 24 48]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOINT_MIX = {8: 1, 12: 9, 16: 9, 20: 6}
ROWS = 512


def child(size: str, counts: list[int], steps: int) -> None:
    """Print {count: samples/s} for this process's genbot (one torch thread)."""
    import time

    import numpy as np
    import torch

    from genbot.policy.config import URMA_PRESETS
    from genbot.policy.urma import URMA

    torch.set_num_threads(1)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    model = URMA(URMA_PRESETS[size])
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, fused=True)
    pool = [j for j, n in JOINT_MIX.items() for _ in range(n)]
    rates = {}
    for count in counts:
        joints = [int(j) for j in rng.choice(pool, count, replace=count > len(pool))]
        sizes = rng.multinomial(ROWS, [1 / count] * count)
        keep = [(j, n) for j, n in zip(joints, sizes) if n > 0]
        ds = [torch.randn(j, 18) for j, _ in keep]
        obs = [torch.randn(n, j, 3) for j, n in keep]
        general = [torch.randn(n, 20) for _, n in keep]
        targets = [torch.randn(n, j) for j, n in keep]

        def step() -> None:
            out = model(ds, obs, general)
            loss = sum(((y - t) ** 2).sum() for y, t in zip(out, targets)) / sum(t.numel() for t in targets)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()

        for _ in range(3):
            step()
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        rates[count] = ROWS * steps / (time.perf_counter() - t0)
    print(json.dumps(rates))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--src", action="append", help="a genbot src folder (repeatable; default: this checkout's)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 6, 24, 48])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--sizes", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--child", nargs=2, metavar=("SIZE", "COUNTS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], [int(c) for c in args.child[1].split(",")], args.steps)
        return
    sources = [str(Path(s).resolve()) for s in (args.src or [str(ROOT / "src")])]
    sys.path.insert(0, sources[0])
    from genbot.host import machine_line

    print(machine_line())
    print(f"one optimizer step on {ROWS} rows over R robots (joint counts {JOINT_MIX}), 1 torch thread, "
          f"{args.steps} steps, median of {args.rounds} rounds; R = 1 is the per-robot batch")
    for size in args.sizes:
        runs: dict[str, list[dict[int, float]]] = {s: [] for s in sources}
        for _ in range(args.rounds):
            for src in sources:
                env = {**os.environ, "PYTHONPATH": src, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
                out = subprocess.run([sys.executable, __file__, "--child", size, ",".join(map(str, args.counts)), "--steps", str(args.steps)],
                                     env=env, capture_output=True, text=True, check=True)
                runs[src].append({int(k): v for k, v in json.loads(out.stdout.strip().splitlines()[-1]).items()})
        medians = {src: {c: statistics.median(r[c] for r in rs) for c in args.counts} for src, rs in runs.items()}
        for src, m in medians.items():
            line = "  ".join(f"R={c:>3}: {m[c]:6.0f} ({m[c] / m[args.counts[0]]:.2f}x R={args.counts[0]})" for c in args.counts)
            print(f"{size:5s} URMA  {src}: {line}")
        for src in sources[1:]:
            print(f"{size:5s} URMA  {src} / {sources[0]}: " + "  ".join(
                f"R={c}: {medians[src][c] / medians[sources[0]][c]:.2f}x" for c in args.counts))


if __name__ == "__main__":
    main()
