"""Benchmark: a study stage's throughput on this machine, one task on all cores against one per core.

The CPU study's bill is its experts (about 40 min each on 2 cores), its students' distillation and
its evaluations (every student on 24 test robots and its own, 64 envs x 1,000 steps each). All are
small-tensor work that neither the physics nor torch spreads perfectly over threads, so N tasks side
by side on one thread each may finish more per hour than the same tasks one after another on N
threads; a local pool (`--workers N`, `tasks.pool_threads`) runs them that way. Each stage is timed both ways:
- `experts`: a `cpu`-preset training of quadruped/8 in fresh processes under the CLI's
  OMP_WAIT_POLICY=PASSIVE, the median iteration (collect + update) of each, and iterations per
  second summed over the jobs;
- `distill`: one epoch of a `cpu` URMA student (mixed batches, `distill`'s one thread) on random
  demonstrations of six robots (`distill.write_files`) in fresh processes under the same policy,
  samples per second summed over the jobs;
- `evaluate`: the study's evaluation task (`study.jobs.evaluate_task`, the plan's protocol) of a zoo
  student on `--robots` test quadrupeds through `run_tasks`, in this process (after a 20-step warm-up)
  and on a 1-thread-per-core pool, robots per second and each robot's return both ways.
Nothing else may run meanwhile.
Run: .venv/bin/python benchmarks/side_by_side.py [--stages experts distill evaluate] [--iterations 12] [--json F]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from iteration_child import result, start


def experts(iterations: int, cores: int) -> dict:
    out = {}
    for name, jobs, threads in (("one at a time", 1, cores), ("side by side", cores, 1)):
        env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE", "GENBOT_SIM_THREADS": str(threads)}
        procs = [start(iterations, env, threads) for _ in range(jobs)]
        parts = [result(p) for p in procs]
        per = [p["collect"] + p["update"] for p in parts]
        out[name] = {"jobs": jobs, "threads": threads, "parts": parts, "per_second": sum(1.0 / s for s in per)}
        label = f"{name} ({jobs} x {threads} thread{'s' if threads > 1 else ''})"
        print(f"experts   {label:32s} iteration {sum(per) / jobs:5.2f} s (collect {sum(p['collect'] for p in parts) / jobs:.2f}, "
              f"update {sum(p['update'] for p in parts) / jobs:.2f}); {out[name]['per_second']:.3f} iterations/s, all jobs", flush=True)
    return out


STUDENT = r"""
import json, sys
from pathlib import Path
from genbot.distill.config import DistillConfig
from genbot.distill.train import distill
from genbot.policy.config import URMA_PRESETS
cfg = DistillConfig(mode="mixed", epochs=1, buffer_slices=8, repeat=1, model=URMA_PRESETS["cpu"])
metrics = distill([Path(f) for f in sys.argv[2:]], Path(sys.argv[1]), cfg)
print(json.dumps({"samples_per_second": metrics["history"][0]["samples_per_second"]}))
"""


def students(cores: int) -> dict:
    from distill import write_files

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        files = [str(f) for f in write_files(Path(tmp) / "demos", 1)]
        env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE"}
        for name, jobs in (("one at a time", 1), ("side by side", cores)):
            procs = [subprocess.Popen([sys.executable, "-c", STUDENT, f"{tmp}/{name}_{j}", *files], env=env, stdout=subprocess.PIPE, text=True)
                     for j in range(jobs)]
            rates = [json.loads(p.communicate()[0].strip().splitlines()[-1])["samples_per_second"] for p in procs]
            if any(p.returncode for p in procs):
                raise SystemExit("benchmark: a distillation exited with an error")
            out[name] = {"jobs": jobs, "samples_per_second": rates, "per_second": sum(rates)}
            print(f"distill   {name} ({jobs} x 1 thread){'':16s} {', '.join(f'{r:.0f}' for r in rates)} samples/s; "
                  f"{sum(rates):.0f} samples/s, all jobs", flush=True)
    return out


def evaluations(policy: str, robots: int, cores: int) -> dict:
    from genbot.resources import StageResources
    from genbot.study.campaign.evaluation import protocol
    from genbot.study.jobs import EvaluateTask, evaluate_task
    from genbot.study.plan import COUNT_PLANS
    from genbot.tasks import run_tasks

    plan = COUNT_PLANS["cpu-quadruped"]
    p = protocol(plan)
    tests = plan.robot_ids(plan.test)[:robots]
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        # imports, the policy's first load and the physics' first model out of the timed span (a pool
        # worker pays its own start-up, which is a cost of the pool)
        evaluate_task(EvaluateTask(policy, tests[0], f"{tmp}/warm.json", p["envs"], p["seed"], 20))
        for name, workers in (("one at a time", 1), ("side by side", cores)):
            tasks = [EvaluateTask(policy, rid, f"{tmp}/{workers}_{i}.json", p["envs"], p["seed"], p["max_steps"]) for i, rid in enumerate(tests)]
            t0 = time.perf_counter()
            rows = run_tasks(evaluate_task, tasks, StageResources(workers=workers), lambda t: {"robot": t.robot})
            seconds = time.perf_counter() - t0
            out[name] = {"workers": workers, "seconds": seconds, "per_second": len(tasks) / seconds,
                         "returns": {r["robot"]: r["mean_return"] for r in rows}}
            print(f"evaluate  {name} ({workers} worker{'s' if workers > 1 else ''}){'':18s} {len(tasks)} robots in {seconds:6.1f} s: "
                  f"{out[name]['per_second']:.3f} robots/s; returns {', '.join(f'{v:.2f}' for v in out[name]['returns'].values())}",
                  flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stages", nargs="+", choices=("experts", "distill", "evaluate"), default=["experts", "distill", "evaluate"])
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--policy", default="zoo:student/cpu-quadruped/n03-s0", help="the evaluated policy")
    parser.add_argument("--robots", type=int, default=4, help="test quadrupeds evaluated")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    from genbot.host import machine_line

    cores = os.cpu_count() or 1
    print(machine_line())
    results: dict = {"machine": machine_line()}
    if "experts" in args.stages:
        results["experts"] = experts(args.iterations, cores)
    if "distill" in args.stages:
        results["distill"] = students(cores)
    if "evaluate" in args.stages:
        results["evaluate"] = evaluations(args.policy, args.robots, cores)
    for stage in ("experts", "distill", "evaluate"):
        if stage in results:
            ratio = results[stage]["side by side"]["per_second"] / results[stage]["one at a time"]["per_second"]
            results[stage]["ratio"] = ratio
            print(f"{stage}: side by side / one at a time = {ratio:.2f}x the throughput")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
