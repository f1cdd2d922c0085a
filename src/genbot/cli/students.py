"""The students: collect an expert's demonstrations, distil them into one URMA offline or by DAgger,
export it to ONNX and plot its latents."""

from __future__ import annotations

import argparse
from pathlib import Path

from genbot.cli.args import (
    COUNT, NONNEGATIVE_FLOAT, POSITIVE, POSITIVE_FLOAT, THREADS, UNIT_INTERVAL, add_resource_args, add_robot_file_args, command, stage_resources,
)
from genbot.cli.console import progress_bar, rich_console
from genbot.cli.inputs import policy_env, policy_from, robot_from, slug, urma_from
from genbot.data.config import CollectConfig
from genbot.distill.config import DaggerConfig, DistillConfig
from genbot.errors import GenbotError
from genbot.policy.config import URMA_PRESETS


def cmd_collect(args: argparse.Namespace) -> None:
    from genbot.data.demos import bytes_per_sample, collect, validate

    res = stage_resources(args).resolved()
    policy = policy_from(args.expert, res.device)
    source = args.robot or policy.robot
    if not source:
        raise GenbotError(f"--robot: {args.expert} does not name its robot; pass --robot")
    robot = robot_from(source, args)
    out = args.out or Path("runs") / "demos" / f"{slug(source)}.h5"
    cfg = CollectConfig(steps=args.steps, num_envs=args.envs, float16=args.float16, compression=args.compression,
                        backend=res.backend, device=res.device)
    console = rich_console()
    with progress_bar(console, "collect") as progress:
        task = progress.add_task("steps", total=args.steps, status="")
        collect(policy, robot, out, cfg, source, on_block=lambda step: progress.update(task, completed=step), overwrite=args.overwrite,
                env_config=policy_env(policy, args.set))
    info = validate(out)
    sizes = bytes_per_sample(robot.description.num_joints, 2 if args.float16 else 4)
    console.print(f"{out}: {info}; bytes per sample {sizes['genbot']} (paper layout {sizes['paper']}); file {out.stat().st_size} bytes")


def cmd_validate_data(args: argparse.Namespace) -> None:
    from genbot.data.demos import validate

    for path in args.files:
        print(f"{path}: ok {validate(path)}")


def cmd_distill(args: argparse.Namespace) -> None:
    files = sorted(args.data.glob("*.h5")) if args.data.is_dir() else []
    if not files:  # checked before torch loads (seconds)
        raise GenbotError(f"--data {args.data}: no .h5 demonstration files there")
    import h5py

    from genbot.cpu_threads import auto_threads
    from genbot.distill.train import distill
    from genbot.generate.splits import select
    from genbot.generate.variants import RobotId, is_id

    if args.robots:
        wanted = {r.id for r in select(args.robots)}
        chosen = []
        for path in files:
            with h5py.File(path, "r") as f:
                robot = str(f.attrs.get("robot", ""))
            if is_id(robot) and str(RobotId.parse(robot)) in wanted:
                chosen.append(path)
        files = chosen
        if not files:
            raise GenbotError(f"--robots {args.robots}: none of the files in {args.data} belong to that selection")
    cfg = DistillConfig(mode=args.mode, epochs=args.epochs, batch_size=args.batch_size, buffer_slices=args.buffer_slices,
                        repeat=args.repeat, weight_decay=args.weight_decay, learning_rate=args.lr,
                        description_noise=args.description_noise)
    device = stage_resources(args).resolved().device
    threads, on_cpu = args.threads, device.split(":")[0] == "cpu"
    if threads == "auto":  # the idle cores: two threads pay idle, one is faster beside a busy process (genbot.cpu_threads)
        threads = auto_threads() if on_cpu else None
    console = rich_console()
    where = ""
    if on_cpu:
        where = f", {threads} torch thread" + ("s" if threads > 1 else "") + (" (the idle cores)" if args.threads == "auto" else "")
    console.print(f"distilling {len(files)} robots ({cfg.mode}, {cfg.epochs} epochs{where}) -> {args.out}")
    with progress_bar(console, "distill") as progress:
        task = progress.add_task("updates", total=None, status="")
        metrics = distill(files, args.out, cfg, device=device, resume=args.resume, threads=threads,
                          on_step=lambda row: progress.update(task, completed=row["step"], status=f"epoch {row['epoch']} loss {row['loss']:.4f}"))
    best = metrics["best_val_loss"]  # None on the ranks of a DDP run that do not validate
    console.print(f"best validation loss {'-' if best is None else f'{best:.5f}'}; checkpoints in {args.out}")


def cmd_distill_online(args: argparse.Namespace) -> None:
    from genbot.distill.online import dagger

    policies = [policy_from(spec, "cpu") for spec in args.experts]
    names = []
    for spec, policy in zip(args.experts, policies):
        if not getattr(policy, "robot", None):
            raise GenbotError(f"expert {spec}: does not name its robot (online distillation needs an expert run or zoo entry)")
        names.append(policy.robot)
    from genbot.policy.student import URMAPolicy
    from genbot.zoo import resolve

    init_file = resolve(args.init) if args.init else None
    init = URMAPolicy(init_file) if init_file else None
    model = URMA_PRESETS[args.model or "paper"] if init is None else init.model.cfg
    if init is not None and args.model and URMA_PRESETS[args.model] != model:
        raise GenbotError(f"--model {args.model}: the warm start {args.init} is another size; leave --model out with --init")
    beta_rounds = args.beta_rounds if args.beta_rounds is not None else (0 if init else DaggerConfig.beta_rounds)
    cfg = DaggerConfig(rounds=args.rounds, num_envs=args.envs, steps_per_round=args.steps_per_round, beta_rounds=beta_rounds,
                       passes=args.passes, learning_rate=args.lr, eval_every=args.eval_every, seed=args.seed, model=model)
    console = rich_console()
    console.print(f"online distillation (DAgger) of {len(names)} experts, {cfg.rounds} rounds -> {args.out}")
    with progress_bar(console, "dagger") as progress:
        task = progress.add_task("rounds", total=cfg.rounds, status="")

        def update(row: dict) -> None:
            val = f"  val return {row['val_return']:.2f}" if "val_return" in row else ""
            progress.update(task, completed=row["round"] + 1, status=f"beta {row['beta']:.2f} loss {row['loss']:.4f}{val}")

        metrics = dagger([(n, robot_from(n)) for n in names], policies, args.out, cfg, on_round=update,
                         init=init_file)
    console.print(f"best validation return {metrics['best_val_return']:.2f} in {metrics['wall_seconds']:.0f} s; student {args.out / 'best.pt'}")


def cmd_export(args: argparse.Namespace) -> None:
    from genbot.policy.export import export_onnx

    print(f"onnx: {export_onnx(urma_from(args.policy).model, args.onnx)}")


def cmd_latents(args: argparse.Namespace) -> None:
    from genbot.analysis.latents import METHODS, analyse
    from genbot.generate.splits import select
    from genbot.generate.variants import parse_id

    methods = tuple(args.methods.split(",")) if args.methods else METHODS
    if not methods or set(methods) - set(METHODS):
        raise GenbotError(f"--methods {args.methods}: expected a comma-separated subset of {','.join(METHODS)}")
    policy = urma_from(args.policy)
    refs = select(args.robots)
    ids = [r.id for r in refs]
    robots = [robot_from(i) for i in ids]
    variants = [parse_id(i) for i in ids]
    paths = analyse(policy.model, robots, ids, [v.robot_class for v in variants], [v.knees for v in variants], args.out, methods)
    print("\n".join(str(p) for p in paths))


def register(sub: argparse._SubParsersAction) -> None:
    """This module's subcommands, on the `genbot` parser's `sub`."""
    p = command(sub, "collect", help="roll out an expert and write its demonstrations (HDF5)")
    p.add_argument("expert", help="zoo id, expert checkpoint, run folder or actor file")
    p.add_argument("--robot", help="robot (default: the one the expert was trained on)")
    p.add_argument("--steps", type=POSITIVE, default=CollectConfig.steps)
    p.add_argument("--out", type=Path, help="file (default runs/demos/<robot>.h5)")
    p.add_argument("--float16", action="store_true")
    p.add_argument("--compression", choices=("gzip", "lzf"))
    p.add_argument("--overwrite", action="store_true", help="replace an existing file recorded with other settings")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="an env field on top of the expert's run config (repeatable)")
    add_resource_args(p, envs_default=CollectConfig.num_envs)
    add_robot_file_args(p)
    p.set_defaults(func=cmd_collect)

    p = command(sub, "validate-data", help="check demonstration files")
    p.add_argument("files", nargs="+", type=Path)
    p.set_defaults(func=cmd_validate_data)

    p = command(sub, "distill", help="distill demonstrations into one URMA policy")
    p.add_argument("--data", type=Path, required=True, help="folder of demonstration .h5 files")
    p.add_argument("--robots", help="selection of robots to use (default: every file)")
    p.add_argument("--out", type=Path, default=Path("runs/urma"))
    p.add_argument("--mode", default=DistillConfig.mode, choices=("per-robot", "mixed"))
    p.add_argument("--epochs", type=POSITIVE, default=DistillConfig.epochs)
    p.add_argument("--batch-size", type=POSITIVE, default=DistillConfig.batch_size)
    p.add_argument("--buffer-slices", type=POSITIVE, default=DistillConfig.buffer_slices)
    p.add_argument("--repeat", type=POSITIVE, default=DistillConfig.repeat)
    p.add_argument("--lr", type=POSITIVE_FLOAT, default=DistillConfig.learning_rate)
    p.add_argument("--weight-decay", type=NONNEGATIVE_FLOAT, default=DistillConfig.weight_decay)
    p.add_argument("--description-noise", type=UNIT_INTERVAL, default=DistillConfig.description_noise, metavar="SIGMA",
                   help="scale each robot's description by 1 + SIGMA N(0, 1) per batch (the study's plans use 0.1; 0: the paper's cloning)")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--threads", type=THREADS, default="auto",
                   help="torch threads on the CPU, or auto (the default): the cores idle at the start (genbot.cpu_threads)")
    add_resource_args(p, backend=False)
    p.set_defaults(func=cmd_distill)

    p = command(sub, "distill-online", help="distil experts into one URMA by DAgger (the student drives, experts label)")
    p.add_argument("experts", nargs="+", help="zoo ids or expert run folders, one per training robot")
    p.add_argument("--out", type=Path, default=Path("runs/urma_online"))
    p.add_argument("--rounds", type=POSITIVE, default=DaggerConfig.rounds)
    p.add_argument("--envs", type=POSITIVE, default=DaggerConfig.num_envs)
    p.add_argument("--steps-per-round", type=POSITIVE, default=DaggerConfig.steps_per_round)
    p.add_argument("--beta-rounds", type=COUNT,
                   help=f"rounds over which the expert's share of driving falls to 0 (default: {DaggerConfig.beta_rounds}, 0 with --init)")
    p.add_argument("--passes", type=POSITIVE_FLOAT, default=DaggerConfig.passes, help="gradient samples per round / new samples")
    p.add_argument("--lr", type=POSITIVE_FLOAT, default=DaggerConfig.learning_rate)
    p.add_argument("--eval-every", type=COUNT, default=DaggerConfig.eval_every, help="rounds between validation evaluations (0: only at the end)")
    p.add_argument("--model", choices=tuple(URMA_PRESETS),
                   help="student size (genbot.policy.config.URMA_PRESETS; default: paper, or the warm start's)")
    p.add_argument("--init", metavar="STUDENT",
                   help="warm start: a zoo student id or URMA checkpoint (e.g. offline cloning's best.pt); the student drives from round 0")
    p.add_argument("--seed", type=COUNT, default=DaggerConfig.seed)
    p.set_defaults(func=cmd_distill_online)

    p = command(sub, "export", help="export a URMA checkpoint to ONNX (any joint count)")
    p.add_argument("policy", help="zoo id, URMA checkpoint, run folder or weights file")
    p.add_argument("--onnx", type=Path, required=True)
    p.set_defaults(func=cmd_export)

    p = command(sub, "latents", help="t-SNE/PCA/UMAP of a URMA's action and joint-description latents")
    p.add_argument("policy", help="zoo id, checkpoint, run folder or weights file")
    p.add_argument("--robots", default="all", help="selection (default: all 1,012 robots)")
    p.add_argument("--out", type=Path, default=Path("runs/latents"))
    p.add_argument("--methods", help="comma-separated subset of tsne,pca,umap")
    p.set_defaults(func=cmd_latents)
