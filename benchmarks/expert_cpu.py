"""Benchmark: train quadruped/8 (the Go2-like reference) with the `cpu` preset for a fixed wall clock.

Issue 4 target: evaluation return >= 30 of 60 after 60 minutes on 2 cores, under the paper's
protocol (curriculum 1, full randomisation, return until first termination or 1000 steps).
Prints the learning curve (training return, curriculum, steps/s) and evaluates every saved
checkpoint, so the curve has evaluation points, each with its gait signature: the share of steps
with both feet of a left/right pair airborne, which T15 penalises; the same share in training,
over iterations 200-299, is printed as the gait's early signature. Baselines in the same run: a
policy that always outputs zero (targets at the nominal pose) under the same protocol, and the
training throughput of the preset with its PPO update in float32 instead of the preset's
precision, and with elliptic friction cones (the physics before GenBot switched to pyramidal
ones) instead of pyramidal (`--skip-throughput` leaves these two out).
Run: .venv/bin/python benchmarks/expert_cpu.py [--minutes 60] [--out runs/bench_expert] [--seed 42]
[--curriculum-step 0.07] [--skip-throughput]
Screening variants (not the issue's protocol): --envs N, --set FIELD=JSON (any ExpertConfig
field), --max-steps S (stop at S env steps, so runs compare at equal samples) and --threads T
with GENBOT_SIM_THREADS=T (two 1-thread runs side by side).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import genbot  # noqa: F401  (sets OMP_WAIT_POLICY=PASSIVE, as the CLI runs: before torch loads OpenMP)
import mujoco
import torch

from genbot.experts.config import ExpertConfig, expert_config
from genbot.host import machine_line
from genbot.experts.evaluate import evaluate
from genbot.experts.policy import ExpertPolicy, NominalPosePolicy
from genbot.experts.train import train_expert
from genbot.generate.importer import import_robot
from genbot.generate.robot import RobotModel

ROBOT = "quadruped/8"
EARLY_GAIT = (200, 300)
"""Iterations whose training gait the benchmark reports: the robot walks by then, at c of about 0.1,
and a run's gait is already set (docs/experiments/2026-12-17-benchmark-diary.md: the gait is set by iteration 200-300)."""


def throughput(robot, cfg, iterations: int = 16) -> float:
    """Median training steps/s (rollout + PPO update) over a short fresh run."""
    with tempfile.TemporaryDirectory() as tmp:
        rows: list[float] = []
        train_expert(robot, Path(tmp), cfg, iterations=iterations, on_iteration=lambda r: rows.append(r["/perf/steps_per_second"]))
    return statistics.median(rows[2:])


def pairs(r) -> str:
    return " ".join(f"{share:.2f}" for share in r.pair_airborne)


def with_elliptic_cones(robot: RobotModel) -> RobotModel:
    spec = robot.spec.copy()
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    return RobotModel.from_spec(spec, robot.description)


def parse_override(item: str) -> tuple[str, object]:
    name, sep, value = item.partition("=")
    fields = {f.name for f in dataclasses.fields(ExpertConfig)}
    if not sep or name not in fields:
        raise SystemExit(f"--set {item}: expected FIELD=JSON with FIELD one of {', '.join(sorted(fields))}")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        raise SystemExit(f"--set {item}: the value is not JSON (e.g. 1, 0.5, true)") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=Path("runs/bench_expert"))
    parser.add_argument("--eval-envs", type=int, default=256)
    parser.add_argument("--save-interval", type=int, default=150)
    parser.add_argument("--seed", type=int, default=None, help="training seed (default: the preset's)")
    parser.add_argument("--curriculum-step", type=float, default=None, help="curriculum step (default: the preset's)")
    parser.add_argument("--envs", type=int, default=None, help="training envs (default: the preset's 512)")
    parser.add_argument("--max-steps", type=float, default=None, help="also stop after this many env steps (screening runs)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=JSON", help="override an ExpertConfig field, e.g. num_mini_batches=1")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (set GENBOT_SIM_THREADS for the physics)")
    parser.add_argument("--skip-throughput", action="store_true", help="skip the float32 and elliptic-cone throughput baselines")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cfg = expert_config("cpu", seed=args.seed, curriculum_step=args.curriculum_step, num_envs=args.envs, save_interval=args.save_interval,
                        **dict(parse_override(item) for item in args.set))
    max_iterations = 100000 if args.max_steps is None else int(args.max_steps // (cfg.num_envs * cfg.num_steps_per_env))
    cfg = replace(cfg, iterations={name: max_iterations for name in cfg.iterations})
    shutil.rmtree(args.out, ignore_errors=True)
    robot = import_robot(ROBOT)
    host = machine_line()
    print(f"machine: {host}", flush=True)
    curve, early_gait = [], []

    def log(row: dict) -> None:
        gait = statistics.mean(v for k, v in row.items() if k.startswith("/gait/pair_airborne_"))
        if EARLY_GAIT[0] <= row["iteration"] < EARLY_GAIT[1]:
            early_gait.append(gait)
        if row["iteration"] % 25 == 0:
            curve.append({k: row.get(k) for k in ("iteration", "/episode/return", "/env/curriculum", "/perf/steps_per_second", "/episode/length")})
            curve[-1]["/gait/pair_airborne"] = gait
            print(json.dumps(curve[-1]), flush=True)

    start = time.time()
    metrics = train_expert(robot, args.out, cfg, robot_source=ROBOT, on_iteration=log, max_seconds=args.minutes * 60)
    print(f"trained {metrics['iterations']} iterations, {metrics['env_steps']:.3g} env steps in {time.time() - start:.0f} s "
          f"({metrics['env_steps'] / (time.time() - start):.0f} steps/s incl. PPO updates)")
    if early_gait:
        print(f"training share of steps with a foot pair airborne, iterations {EARLY_GAIT[0]}-{EARLY_GAIT[1] - 1}: "
              f"{statistics.mean(early_gait):.3f} (the gait's early signature)")
    steps_per_iter = cfg.num_envs * cfg.num_steps_per_env
    print(f"{'iteration':>9s} {'env steps':>10s} {'eval return @c=1':>17s} {'length':>7s} {'fell':>5s} {'xy err':>7s} {'pairs airborne':>15s}")
    checkpoints = sorted((args.out / "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    for path in checkpoints:
        it = int(path.stem.split("_")[1])
        r = evaluate(ExpertPolicy(path), robot, ROBOT, num_envs=args.eval_envs)
        print(f"{it:9d} {it * steps_per_iter:10.3g} {r.mean_return:17.2f} {r.mean_length:7.0f} {r.fall_fraction:5.0%} {r.xy_tracking_error:7.3f} {pairs(r):>15s}", flush=True)
    final = evaluate(ExpertPolicy(args.out), robot, ROBOT, num_envs=args.eval_envs)
    baseline = evaluate(NominalPosePolicy(), robot, ROBOT, num_envs=args.eval_envs)
    print(f"baseline (zero actions) evaluation return {baseline.mean_return:.2f}")
    summary = {"machine": host, "curve": curve, "metrics": metrics, "final_eval": final.summary(),
               "early_gait": statistics.mean(early_gait) if early_gait else None}
    (args.out / "benchmark.json").write_text(json.dumps(summary, indent=1))
    print(f"final evaluation return {final.mean_return:.2f} / 60 (target 30 -> {final.mean_return / 30:.2f}x); "
          f"share of steps with a foot pair airborne (front, hind): {pairs(final)}")
    if args.skip_throughput:
        return
    preset = throughput(robot, cfg)
    if cfg.uses_mixed_precision("cpu"):
        fp32 = throughput(robot, replace(cfg, mixed_precision=False))
        print(f"throughput: preset (bf16 PPO update) {preset:.0f} steps/s, float32 update {fp32:.0f} steps/s -> {preset / fp32:.2f}x")
    elliptic = throughput(with_elliptic_cones(robot), cfg)
    print(f"throughput: preset (pyramidal cones) {preset:.0f} steps/s, elliptic cones {elliptic:.0f} steps/s -> {preset / elliptic:.2f}x")


if __name__ == "__main__":
    main()
