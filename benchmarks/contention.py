"""Benchmark: an expert's PPO iteration on an idle machine and beside one busy process.

With one other process spinning on a core, OpenMP worker threads that spin at their barriers
(libgomp's default, OMP_WAIT_POLICY=ACTIVE for a while) stall the PPO update: on a 2-core machine
it went from about 1.4 s to 16 s. This runs a short `cpu`-preset training of quadruped/8 in a fresh
process per configuration (the wait policy must be set before the OpenMP runtime starts), idle and
beside `python -c 'while 1: pass'`, and prints the median iteration (collect + update) and the
contended/idle ratio per wait policy (`PASSIVE@1`: that policy with one torch thread; the physics
keeps its own threads). Target: contended <= 2.5x idle, idle not slower than before.
Run: .venv/bin/python benchmarks/contention.py [--iterations 10] [--policies default PASSIVE PASSIVE@1 spin=10000]
"""

from __future__ import annotations

import argparse
import json
import os

from busy import busy_process
from iteration_child import result, start


def policy_env(policy: str) -> dict[str, str]:
    """This process's environment with one OpenMP wait configuration: `default` (libgomp's own),
    `PASSIVE` or `ACTIVE` (OMP_WAIT_POLICY), or `spin=N` (no policy, GOMP_SPINCOUNT=N: spin N
    rounds at a barrier, then sleep)."""
    env = dict(os.environ)
    for var in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT"):
        env.pop(var, None)
    if policy.startswith("spin="):
        env["GOMP_SPINCOUNT"] = policy.removeprefix("spin=")
    elif policy != "default":
        env["OMP_WAIT_POLICY"] = policy
    return env


def measure(policy: str, iterations: int, busy: bool) -> dict[str, float]:
    name, _, threads = policy.partition("@")  # `PASSIVE@1`: that policy on T=1 torch threads
    env = policy_env(name)
    with busy_process(busy):
        return result(start(iterations, env, int(threads or 0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--policies", nargs="+", default=["default", "PASSIVE"])
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    from genbot.host import machine_line

    print(machine_line())
    print(f"{'OMP_WAIT_POLICY':16s} {'idle collect':>13s} {'idle update':>12s} {'busy collect':>13s} {'busy update':>12s} {'busy/idle iteration':>20s}")
    results = {}
    for policy in args.policies:
        idle, busy = measure(policy, args.iterations, False), measure(policy, args.iterations, True)
        ratio = (busy["collect"] + busy["update"]) / (idle["collect"] + idle["update"])
        results[policy] = {"idle": idle, "busy": busy, "ratio": ratio}
        print(f"{policy:16s} {idle['collect']:13.2f} {idle['update']:12.2f} {busy['collect']:13.2f} {busy['update']:12.2f} {ratio:20.2f}", flush=True)
    base = args.policies[0]
    for policy in args.policies[1:]:
        a, b = results[base]["idle"], results[policy]["idle"]
        print(f"idle iteration {policy} / {base}: {(b['collect'] + b['update']) / (a['collect'] + a['update']):.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
