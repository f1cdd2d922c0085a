"""Benchmark: generate all 1,012 GenBot-1K robots (MJCF + URDF + JSON + descriptors, compile-checked).

Target (issue 2): under 60 s on 2 cores. Baseline measured in the same run: the same generation
with one worker process, so the figure reads as a parallel speed-up as well as against the target.
Run: .venv/bin/python benchmarks/generate.py [--skip-baseline]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from genbot.generate.dataset import generate

TARGET_S = 60.0


def timed(jobs: int) -> float:
    out = Path(tempfile.mkdtemp(prefix="genbot-bench-"))
    try:
        start = time.perf_counter()
        report = generate(out, jobs=jobs)
        elapsed = time.perf_counter() - start
        assert len(report.rows) == 1012
        return elapsed
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-baseline", action="store_true")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    full = timed(cores)
    print(f"generate 1012 robots, {cores} workers: {full:.1f} s ({1e3 * full / 1012:.1f} ms/robot); "
          f"target {TARGET_S:.0f} s -> {full / TARGET_S:.2f}x of target")
    if not args.skip_baseline and cores > 1:
        single = timed(1)
        print(f"baseline, 1 worker: {single:.1f} s; speed-up {single / full:.2f}x")


if __name__ == "__main__":
    main()
