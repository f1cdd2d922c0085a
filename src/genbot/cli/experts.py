"""The experts: train one robot's PPO expert or many at once, evaluate a policy under the paper's
protocol, and film a rollout."""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

from genbot.cli.args import (
    COUNT, POSITIVE, UNIT_INTERVAL, add_resource_args, add_robot_file_args, add_sim_args, command, stage_resources,
)
from genbot.cli.console import progress_bar, rich_console
from genbot.cli.inputs import policy_env, policy_from, robot_from, slug
from genbot.config import apply_sets
from genbot.errors import GenbotError
from genbot.experts.config import PRECISIONS
from genbot.experts.protocol import EvalProtocol


def cmd_train_expert(args: argparse.Namespace) -> None:
    import torch

    from genbot.experts.config import expert_config
    from genbot.experts.train import train_expert

    if args.threads:
        torch.set_num_threads(args.threads)
    from genbot.envs import EnvConfig
    from genbot.experts.config import ENV_FIELDS_OWNED
    from genbot.generate.variants import is_id
    from genbot.host import check_device

    cfg = expert_config(args.preset, num_envs=args.envs, save_interval=args.save_interval, seed=args.seed)
    if args.precision:
        cfg = replace(cfg, mixed_precision=PRECISIONS[args.precision])
    owned = [t for t in args.set or [] if t.split("=")[0].split(".")[:2] in [["env", f] for f in ENV_FIELDS_OWNED]]
    if owned:
        raise GenbotError(f"--set {owned[0]}: the expert config owns that field; use --set expert.{owned[0].split('.', 1)[1]}")
    trees = apply_sets({"env": EnvConfig(), "expert": cfg}, args.set)
    cfg = trees["expert"]
    args.backend = args.backend or cfg.backend
    args.device = args.device or ("cuda:0" if args.backend == "warp" else "cpu")
    check_device(args.backend, args.device)
    robot = robot_from(args.robot, args)
    total = args.iterations if args.iterations is not None else cfg.iterations_for(robot.description.robot_class)
    out = args.out or Path("runs") / "experts" / slug(args.robot)
    # A robot file is recorded relative to the run folder, so the run still finds it from elsewhere.
    source = args.robot if is_id(args.robot) else os.path.relpath(Path(args.robot).resolve(), out.resolve())
    console = rich_console()
    console.print(f"training {args.robot} ({robot.description.robot_class}, {robot.description.num_joints} joints), preset {args.preset}: "
                  f"{cfg.num_envs} envs x {cfg.num_steps_per_env} steps x {total} iterations, "
                  f"rollout and PPO update in {'bf16' if cfg.uses_mixed_precision(args.device) else 'fp32'} -> {out}")
    with progress_bar(console, "train") as progress:
        task = progress.add_task("iterations", total=total, status="")

        def update(row: dict) -> None:
            ret = row.get("/episode/return")
            status = f"{row['/perf/steps_per_second']:.0f} steps/s  return {ret:.1f}" if ret is not None else f"{row['/perf/steps_per_second']:.0f} steps/s"
            progress.update(task, completed=row["iteration"] + 1, status=status + f"  curriculum {row.get('/env/curriculum', 0):.2f}")

        metrics = train_expert(robot, out, cfg, iterations=total, backend=args.backend, device=args.device,
                               resume=args.resume, robot_source=source, on_iteration=update, verbose=args.verbose,
                               env_config=trees["env"])
    console.print(f"done: {json.dumps(metrics)}")


def cmd_evaluate(args: argparse.Namespace) -> None:
    from rich.table import Table

    from genbot.experts.evaluate import evaluate
    from genbot.io import atomic_write_json

    res = stage_resources(args).resolved()
    policy = policy_from(args.policy, res.device)
    env_config = policy_env(policy, args.set)
    runs = [evaluate(policy, robot_from(r, args), r, num_envs=args.envs, backend=res.backend, device=res.device, seed=args.seed,
                     env_config=env_config) for r in args.robots]
    results = [r.summary() for r in runs]
    table = Table(title=f"evaluation of {args.policy} (curriculum 1, {args.envs} envs, up to 1000 steps)")
    for col in ("robot", "mean return", "std", "mean length", "fell", "xy error (m/s)"):
        table.add_column(col)
    for r in results:
        table.add_row(r["robot"], f"{r['mean_return']:.2f}", f"{r['std_return']:.2f}", f"{r['mean_length']:.0f}",
                      f"{r['fall_fraction']:.0%}", f"{r['xy_tracking_error']:.3f}")
    rich_console().print(table)
    if args.json:
        atomic_write_json(args.json, {"policy": str(args.policy), "results": [{**r.summary(), "config": r.config} for r in runs]})


def cmd_experts(args: argparse.Namespace) -> None:
    from rich.table import Table

    from genbot.experts.fanout import run_experts
    from genbot.generate.splits import select

    ids = [r.id for r in select(args.robots)]
    console = rich_console()
    console.print(f"{len(ids)} robots, executor {args.executor or 'local'}, preset {args.preset} -> {args.out}")
    with progress_bar(console, "experts") as progress:
        task = progress.add_task("robots", total=len(ids), status="")
        rows = run_experts(
            ids, args.out, args.preset, stage_resources(args), iterations=args.iterations, num_envs=args.envs,
            on_done=lambda row: progress.update(task, advance=1, status=f"{row['robot']}: {row['status']}"),
        )
    table = Table(title="experts")
    for col in ("robot", "status", "seconds", "final train return"):
        table.add_column(col)
    for r in rows:
        ret = r.get("final_train_return")
        table.add_row(r["robot"], r["status"], f"{r['seconds']:.0f}", "" if ret is None else f"{ret:.1f}")
    console.print(table)
    if any(r["status"].startswith("failed") for r in rows):
        raise GenbotError(f"{sum(r['status'].startswith('failed') for r in rows)} of {len(rows)} robots failed (see the table)")


def cmd_play(args: argparse.Namespace) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from genbot.experts.play import play

    policy = policy_from(args.policy, "cpu")
    out = play(policy, robot_from(args.robot, args), args.video, steps=args.steps, curriculum=args.curriculum,
               env_config=policy_env(policy, args.set))
    print(f"video: {out}")


def register(sub: argparse._SubParsersAction) -> None:
    """This module's subcommands, on the `genbot` parser's `sub`."""
    p = command(sub, "train-expert", help="train one robot's PPO expert (rsl-rl)")
    p.add_argument("robot", help="CLASS/INDEX, URDF or MJCF")
    p.add_argument("--preset", default="cpu", help="paper (Table 3), cpu (512 envs, sized for 2 cores) or gpu (Table 3 on MuJoCo Warp, bf16 where native)")
    p.add_argument("--iterations", type=COUNT, help="PPO iterations (default: the preset's for the class)")
    p.add_argument("--out", type=Path, help="run folder (default runs/experts/<robot>)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's latest checkpoint")
    p.add_argument("--save-interval", type=POSITIVE, help="checkpoint every N iterations")
    p.add_argument("--seed", type=COUNT)
    p.add_argument("--threads", type=POSITIVE, help="torch threads")
    p.add_argument("--verbose", action="store_true", help="also print rsl-rl's dump of both networks")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="a config field, e.g. env.randomization.action_delay_chance=0.1 or expert.learning_rate=5e-4 (repeatable)")
    p.add_argument("--precision", choices=PRECISIONS,
                   help="precision of the PPO update and the rollout's network passes (default: the preset's; auto = bf16 where the hardware has it natively)")
    add_sim_args(p)
    add_robot_file_args(p)
    p.set_defaults(func=cmd_train_expert)

    p = command(sub, "evaluate", help="the paper's evaluation protocol for a policy on robots")
    p.add_argument("policy", help="zoo id (zoo:expert/quadruped/0011), checkpoint, run folder or weights file")
    p.add_argument("robots", nargs="+")
    p.add_argument("--json", type=Path, help="write the results here")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="an env field on top of the policy's run config, e.g. env.randomization.push_probability=0 (repeatable)")
    p.add_argument("--seed", type=COUNT, default=EvalProtocol.seed)
    add_resource_args(p, envs_default=EvalProtocol.num_envs)
    add_robot_file_args(p)
    p.set_defaults(func=cmd_evaluate)

    p = command(sub, "experts", help="train experts for many robots (local pool or Ray)")
    p.add_argument("--robots", required=True, help="selection, e.g. quadruped:train, all:train@0.2, ids")
    p.add_argument("--out", type=Path, default=Path("runs/experts"))
    p.add_argument("--preset", default="cpu")
    p.add_argument("--iterations", type=COUNT)
    add_resource_args(p)
    p.add_argument("--envs", type=POSITIVE, help="parallel envs (default: the preset's)")
    p.set_defaults(func=cmd_experts)

    p = command(sub, "play", help="render a policy rollout to MP4 (headless: MUJOCO_GL=egl)")
    p.add_argument("policy", help="zoo id, checkpoint, run folder or weights file")
    p.add_argument("robot")
    p.add_argument("--video", type=Path, required=True)
    p.add_argument("--steps", type=POSITIVE, default=500)
    p.add_argument("--curriculum", type=UNIT_INTERVAL, default=0.0, help="randomisation level of the rollout")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="an env field on top of the policy's run config (repeatable)")
    add_robot_file_args(p)
    p.set_defaults(func=cmd_play)
