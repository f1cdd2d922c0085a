"""Benchmark: experts per hour on this machine, one expert on all cores against one per core.

The study's largest bill is its experts (about 40 min each on 2 cores). A PPO iteration of the
`cpu` preset is small-tensor work (512 envs x 24 steps of physics, then 5 x 4 mini-batches of a
[512, 256, 128] MLP), and neither the physics nor torch scales perfectly over threads. So N
experts side by side with one thread each may finish more iterations per hour than the same
experts one after another on N threads; `experts --executor local --workers N` and the count
study's `--workers` run them that way. This times, each in fresh processes under the CLI's
OMP_WAIT_POLICY=PASSIVE: one `cpu`-preset training of quadruped/8 on every core, then one per core
at the same time, and prints the median iteration (collect + update) of each and the ratio of
iterations per second summed over the jobs. Nothing else may run meanwhile.
Run: .venv/bin/python benchmarks/expert_throughput.py [--iterations 12] [--json F]
"""

from __future__ import annotations

import argparse
import json
import os

from iteration_child import result, start


def run(jobs: int, threads: int, iterations: int) -> list[dict[str, float]]:
    """`jobs` trainings at once, each on `threads` threads (torch and physics); their median iteration parts."""
    env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE", "GENBOT_SIM_THREADS": str(threads)}
    procs = [start(iterations, env, threads) for _ in range(jobs)]
    return [result(p) for p in procs]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    from genbot.host import machine_line

    cores = os.cpu_count() or 1
    print(machine_line())
    print(f"{'configuration':34s} {'collect s':>10s} {'update s':>9s} {'iteration s':>12s} {'iterations/s, all jobs':>23s}")
    results = {}
    for name, jobs, threads in (("one expert", 1, cores), ("side by side", cores, 1)):
        parts = run(jobs, threads, args.iterations)
        per = [p["collect"] + p["update"] for p in parts]
        rate = sum(1.0 / s for s in per)
        results[name] = {"jobs": jobs, "threads": threads, "parts": parts, "iterations_per_second": rate}
        label = f"{name} ({jobs} x {threads} thread{'s' if threads > 1 else ''})"
        print(f"{label:34s} {sum(p['collect'] for p in parts) / jobs:10.2f} {sum(p['update'] for p in parts) / jobs:9.2f} "
              f"{sum(per) / jobs:12.2f} {rate:23.3f}")
    ratio = results["side by side"]["iterations_per_second"] / results["one expert"]["iterations_per_second"]
    results["ratio"] = ratio
    print(f"side by side / one expert: {ratio:.2f}x the iterations per hour")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine_line(), **results}, f, indent=1)


if __name__ == "__main__":
    main()
