"""Benchmark: control steps/s of the full locomotion env beside the raw `mujoco.batch` ceiling.

For each robot and env count, the full env (`LocomotionEnv.step` with random actions at
curriculum 1: observations, 18 reward terms, randomisation, pushes, resets) runs for S seconds
while the `mujoco.batch` physics calls inside it (`Batch.step(nstep=4)` on the same model and the
very same states) are timed on their own. The raw ceiling is envs x steps / physics seconds, the
env figure envs x steps / total seconds, so the ratio is the share of the ceiling the env keeps.
(A separate raw loop would simulate other states: fallen robots lying still are cheaper than
robots being reset and falling.) Target (issue 26): at least 0.90. OpenMP waits passively, as under
the CLI. Baseline: the same env with the floor in
MuJoCo's broadphase instead of explicit floor pairs (`EnvConfig.floor_pairs=False`, bit-identical
physics); the two alternate in rounds, so a noisy machine slows both alike, and the last column is
the ratio of their median physics rates. Run: .venv/bin/python benchmarks/env_step.py
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import genbot  # noqa: E402, F401  (sets OMP_WAIT_POLICY=PASSIVE, as the CLI runs: before torch loads OpenMP)

import torch  # noqa: E402

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.generate.importer import import_robot

ROBOTS = ("quadruped/8", "hexapod/8", "humanoid/12")
ENV_COUNTS = (256, 1024)


def measure(env: LocomotionEnv, seconds: float) -> tuple[float, float]:
    """(raw physics steps/s, env steps/s) over the same rollout."""
    sim, physics = env.sim, [0.0]
    inner = sim.step

    def timed_step(nstep: int) -> None:
        start = time.perf_counter()
        inner(nstep)
        physics[0] += time.perf_counter() - start

    sim.step = timed_step
    try:
        actions = torch.zeros(env.num_envs, env.num_actions, device=env.device)
        for _ in range(5):
            env.step(actions.normal_(0.0, 0.5))
        physics[0], count, start = 0.0, 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            env.step(actions.normal_(0.0, 0.5))
            count += 1
        total = time.perf_counter() - start
    finally:
        sim.step = inner
    return count * env.num_envs / physics[0], count * env.num_envs / total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="per configuration, split over the rounds")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--backend", default="cpu")
    parser.add_argument("--envs", type=int, nargs="*", default=list(ENV_COUNTS))
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    results = []
    print(f"torch threads {torch.get_num_threads()}, backend {args.backend}")
    print(f"{'robot':14s} {'envs':>5s} {'raw steps/s':>12s} {'env steps/s':>12s} {'env/raw':>8s} {'broadphase raw':>15s} {'pairs/broadphase':>17s}")
    device = "cuda" if args.backend == "warp" and torch.cuda.is_available() else "cpu"
    for rid in ROBOTS:
        robot = import_robot(rid)
        for n in args.envs:
            envs = {pairs: LocomotionEnv(robot, EnvConfig(num_envs=n, backend=args.backend, device=device, fixed_curriculum=1.0, floor_pairs=pairs))
                    for pairs in (True, False)}
            rates: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
            for _ in range(args.rounds):
                for pairs, env in envs.items():
                    rates[pairs].append(measure(env, args.seconds / args.rounds))
            raw, env_rate = (statistics.median(r[i] for r in rates[True]) for i in (0, 1))
            broadphase = statistics.median(r[0] for r in rates[False])
            print(f"{rid:14s} {n:5d} {raw:12.0f} {env_rate:12.0f} {env_rate / raw:8.2f} {broadphase:15.0f} {raw / broadphase:17.2f}", flush=True)
            results.append({"robot": rid, "envs": n, "raw": raw, "env": env_rate, "broadphase_raw": broadphase})
    if args.json:
        import mujoco

        with open(args.json, "w") as f:
            json.dump({"mujoco": mujoco.__version__, "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
