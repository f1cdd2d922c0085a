"""Benchmark: `genbot view` start-up, from the command to the page being served (HTTP 200), beside
`genbot describe` of the same robot (the same imports and robot build, no server) in the same run.
Medians over `--repeats` runs; with `--policy`, the viewer loads it too.
Run: .venv/bin/python benchmarks/viewer.py [--robot quadruped/11] [--policy zoo:expert/quadruped/0011] [--repeats 3]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import time
import urllib.request

from genbot.host import machine_line


def viewer_startup(robot: str, policy: str | None) -> float:
    args = [sys.executable, "-m", "genbot.cli", "view", robot, "--port", "0", "--seconds", "60"] + (["--policy", policy] if policy else [])
    start = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for line in proc.stdout:
            match = re.search(r"at (http://\S+)", line)
            if match:
                break
        while True:
            try:
                urllib.request.urlopen(match.group(1), timeout=1)
                return time.perf_counter() - start
            except OSError:
                time.sleep(0.05)
    finally:
        proc.terminate()
        proc.wait(timeout=60)


def describe(robot: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "genbot.cli", "describe", robot, "--json"], capture_output=True, check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="quadruped/11")
    parser.add_argument("--policy", default="zoo:expert/quadruped/0011")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    views, baselines = [], []
    for _ in range(args.repeats):
        baselines.append(describe(args.robot))
        views.append(viewer_startup(args.robot, args.policy))
    v, b = statistics.median(views), statistics.median(baselines)
    print(machine_line())
    print(f"genbot view {args.robot} --policy {args.policy}: served after {v:.2f} s (median of {args.repeats}: {', '.join(f'{x:.2f}' for x in views)})")
    print(f"genbot describe {args.robot}: {b:.2f} s; view / describe = {v / b:.2f}x")


if __name__ == "__main__":
    main()
