"""Benchmark: gallery rendering rate (issue 29 target: all 1,012 robots within 10 minutes on 2 cores).

Renders an evenly spaced sample of GenBot-1K (`--robots N`) into fresh folders with 1 worker and
with `--jobs` workers, in the same run, and prints robots/s for each, the parallel speed-up and the
projected time for all 1,012 robots.
Run: MUJOCO_GL=egl .venv/bin/python benchmarks/gallery.py [--robots 48] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from genbot.analysis.gallery import gallery  # noqa: E402
from genbot.generate.variants import all_variants  # noqa: E402
from genbot.host import machine_line  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=48)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    everything = all_variants()
    sample = [everything[i].id for i in range(0, len(everything), max(1, len(everything) // args.robots))][: args.robots]
    rates = {}
    for jobs in (1, args.jobs):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            gallery(sample, Path(tmp), jobs=jobs)
            rates[jobs] = len(sample) / (time.perf_counter() - t0)
    print(machine_line())
    for jobs, rate in rates.items():
        print(f"{jobs} worker(s): {rate:.2f} robots/s, all {len(everything)} in {len(everything) / rate / 60:.1f} min")
    print(f"speed-up {args.jobs} / 1 workers: {rates[args.jobs] / rates[1]:.2f}x")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine_line(), "robots": len(sample), "robots_per_second": rates}, indent=1) + "\n")


if __name__ == "__main__":
    main()
