"""The `genbot` command. Heavy libraries are imported inside each subcommand so `--help` is instant."""

from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering (play, gallery, a study's clips) on headless machines
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

from genbot.data.config import CollectConfig
from genbot.distill.config import DaggerConfig, DistillConfig
from genbot.errors import GenbotError
from genbot.experts.config import PRECISIONS
from genbot.experts.protocol import EvalProtocol
from genbot.generate.tables import CLASSES
from genbot.policy.config import URMA_PRESETS
from genbot.resources import BACKENDS, EXECUTORS, Resources, StageResources


def _int_type(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= `low` (0 means 0, never "the default")."""
    expected = "a positive integer" if low == 1 else f"an integer >= {low}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{text}: expected {expected}")
        return value

    return parse


def _float_type(low: float | None = None, high: float | None = None, low_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number in [low, high] (or (low, high] with `low_open`)."""
    if low is None:
        expected = "a finite number"
    elif high is None:
        expected = "a positive number" if low == 0 and low_open else f"a number >= {low:g}"
    else:
        expected = f"a number in {'(' if low_open else '['}{low:g}, {high:g}]"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}") from None
        below = low is not None and (value <= low if low_open else value < low)
        if value != value or abs(value) == float("inf") or below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text}: expected {expected}")
        return value

    return parse


POSITIVE, COUNT = _int_type(1), _int_type(0)
POSITIVE_FLOAT, NONNEGATIVE_FLOAT, FINITE = _float_type(0.0, low_open=True), _float_type(0.0), _float_type()
UNIT_INTERVAL = _float_type(0.0, 1.0)


class _Parser(argparse.ArgumentParser):
    """argparse's own errors as the one line every GenBot error is (no usage block), exit 2."""

    def error(self, message: str):
        sys.stderr.write(f"genbot: error: {message} (see `{self.prog} --help`)\n")
        sys.exit(2)


def _console():
    """Rich console; when piped, wide enough that tables are not cut to 80 columns."""
    from rich.console import Console

    console = Console()
    return console if console.is_terminal else Console(width=240)


def cmd_generate(args: argparse.Namespace) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from rich.table import Table

    from genbot.generate.dataset import generate, select_variants

    variants = select_variants(args.classes.split(",") if args.classes else None, args.ids.split(",") if args.ids else None)
    console = _console()
    columns = (TextColumn("[bold]generate"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, disable=not console.is_terminal and args.quiet) as progress:
        task = progress.add_task("robots", total=len(variants))
        report = generate(args.out, variants, jobs=args.jobs, on_progress=lambda _: progress.advance(task))
    table = Table(title=f"GenBot-1K in {args.out}",
                  caption="sag: robots whose trunk sinks below half its spawn height while holding the nominal pose "
                          "for 1 s under PD control (a robot too weak for its gains; reported, not removed)")
    for col in ("class", "robots", "test", "joint counts", "sag < 1/2 spawn in 1 s hold", "non-finite"):
        table.add_column(col)
    counts = report.joint_counts()
    for c, row in report.per_class().items():
        joints = ", ".join(f"{j}:{n}" for j, n in counts[c].items())
        table.add_row(c, str(row["robots"]), str(row["test"]), joints, f"{row['sagged']} ({row['sagged'] / row['robots']:.0%})", str(row["non_finite"]))
    console.print(table)


def cmd_stats(args: argparse.Namespace) -> None:
    from rich.table import Table

    from genbot.generate.stats import collect, draw, summary

    metas = collect(args.out)
    png = args.png or args.out / "stats.png"
    draw(metas, png)
    table = Table(title=f"GenBot-1K statistics ({args.out})")
    for col in ("class", "robots", "train", "test", "joints: robots", "height (m)", "mass (kg)", "spawn (m)", "sagged"):
        table.add_column(col)
    for r in summary(metas):
        table.add_row(
            r["class"], str(r["robots"]), str(r["train"]), str(r["test"]),
            ", ".join(f"{j}:{n}" for j, n in r["joints"].items()),
            "%.2f-%.2f" % r["height_m"], "%.1f-%.1f" % r["mass_kg"], "%.3f-%.3f" % r["spawn_m"], str(r["sagged"]),
        )
    console = _console()
    console.print(table)
    console.print(f"figure: {png}")


def cmd_describe(args: argparse.Namespace) -> None:
    from genbot.spec import GENERAL_CONSTANT_FIELDS, JOINT_DESCRIPTOR_FIELDS

    robot = _robot(args.robot, args)
    d = robot.description
    if args.json:
        print(json.dumps({**d.to_dict(), **robot.descriptor_dict()}, indent=1))
        return
    from rich.table import Table

    console = _console()
    m = robot.measurements
    console.print(
        f"[bold]{d.name}[/] ({d.robot_class}): {d.num_joints} joints, feet {', '.join(d.foot_bodies)}, trunk {d.trunk_body}, "
        f"mass {m.mass:.3f} kg, size {' x '.join(f'{v:.3f}' for v in m.dimensions)} m, spawn height {m.spawn_height:.4f} m"
    )
    table = Table(title="joint descriptors d_j")
    table.add_column("joint", no_wrap=True)
    for name, width in JOINT_DESCRIPTOR_FIELDS[:7]:
        table.add_column(name if width == 1 else f"{name} ({width})")
    table.add_column("shared (gains, mass, D)")
    for name, row in zip(d.joint_names, robot.joint_descriptors):
        cells = [" ".join(f"{v:+.3f}" for v in row[0:3]), " ".join(f"{v:+.3f}" for v in row[3:6])]
        cells += [f"{v:+.3f}" for v in row[6:11]]
        table.add_row(name, *cells, " ".join(f"{v:+.3f}" for v in row[11:]))
    console.print(table)
    raw = Table(title=f"joints in physical units (gains Kp {d.kp:g} N m/rad, Kd {d.kd:g} N m s/rad, action scale {d.action_scale:g} rad)")
    for col in ("joint", "nominal (rad)", "range (rad)", "soft range (rad)", "max torque (N m)", "max velocity (rad/s)", "restricted to"):
        raw.add_column(col, no_wrap=True)
    for i, name in enumerate(d.joint_names):
        raw.add_row(name, f"{d.nominal[i]:+.3f}", f"{d.lower[i]:+.3f} .. {d.upper[i]:+.3f}", f"{d.soft_lower[i]:+.3f} .. {d.soft_upper[i]:+.3f}",
                    f"{d.max_torque[i]:.1f}", f"{d.max_velocity[i]:.1f}",
                    f"{d.restricted_joints[name]:g} of its range" if name in d.restricted_joints else "")
    console.print(raw)
    fields = ", ".join(f"{n}({w})" for n, w in GENERAL_CONSTANT_FIELDS)
    console.print(f"o_g constant part ({fields}): " + " ".join(f"{v:+.3f}" for v in robot.general_constants))


def cmd_split(args: argparse.Namespace) -> None:
    from genbot.generate.splits import select

    ids = [r.id for r in select(args.spec, seed=args.seed)]
    if args.json:
        print(json.dumps(ids))
    else:
        print("\n".join(ids))
        print(f"# {len(ids)} robots", file=sys.stderr)


def _slug(source: str) -> str:
    """`quadruped/8` -> `quadruped_0008`; a file path -> its stem."""
    from genbot.generate.variants import RobotId, is_id

    return RobotId.parse(source).slug if is_id(source) else Path(source).stem


def _robot(source: str, args: argparse.Namespace | None = None):
    """A robot from an id or file, with the import options (`_add_robot_file_args`) where given."""
    from genbot.generate.importer import import_robot, parse_assignments

    if args is None or not hasattr(args, "feet"):
        return import_robot(source)
    return import_robot(source, feet=args.feet.split(",") if args.feet else None, nominal=parse_assignments(args.nominal, "--nominal"),
                        robot_class=args.robot_class, max_velocity=args.max_velocity, max_torque=args.max_torque)


def _progress(console, label: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"), console=console,
    )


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
    trees = _apply_sets({"env": EnvConfig(), "expert": cfg}, args.set)
    cfg = trees["expert"]
    args.backend = args.backend or cfg.backend
    args.device = args.device or ("cuda:0" if args.backend == "warp" else "cpu")
    check_device(args.backend, args.device)
    robot = _robot(args.robot, args)
    total = args.iterations if args.iterations is not None else cfg.iterations_for(robot.description.robot_class)
    out = args.out or Path("runs") / "experts" / _slug(args.robot)
    # A robot file is recorded relative to the run folder, so the run still finds it from elsewhere.
    source = args.robot if is_id(args.robot) else os.path.relpath(Path(args.robot).resolve(), out.resolve())
    console = _console()
    console.print(f"training {args.robot} ({robot.description.robot_class}, {robot.description.num_joints} joints), preset {args.preset}: "
                  f"{cfg.num_envs} envs x {cfg.num_steps_per_env} steps x {total} iterations, "
                  f"rollout and PPO update in {'bf16' if cfg.uses_mixed_precision(args.device) else 'fp32'} -> {out}")
    with _progress(console, "train") as progress:
        task = progress.add_task("iterations", total=total, status="")

        def update(row: dict) -> None:
            ret = row.get("/episode/return")
            status = f"{row['/perf/steps_per_second']:.0f} steps/s  return {ret:.1f}" if ret is not None else f"{row['/perf/steps_per_second']:.0f} steps/s"
            progress.update(task, completed=row["iteration"] + 1, status=status + f"  curriculum {row.get('/env/curriculum', 0):.2f}")

        metrics = train_expert(robot, out, cfg, iterations=total, backend=args.backend, device=args.device,
                               resume=args.resume, robot_source=source, on_iteration=update, verbose=args.verbose,
                               env_config=trees["env"])
    console.print(f"done: {json.dumps(metrics)}")


def _policy(spec: str, device: str):
    """A policy from a zoo id (`zoo:expert/quadruped/0011`), a checkpoint, run folder or weights file."""
    from genbot.zoo import load_policy

    return load_policy(spec, device)


def _apply_sets(trees: dict, assignments: list[str] | None) -> dict:
    from genbot.config import apply_sets

    return apply_sets(trees, assignments)


def _policy_env(policy, assignments: list[str] | None):
    """The env config a command runs a policy in: the policy's own run config (experts record it),
    else the paper's MDP, with `--set env.FIELD=JSON` on top."""
    from genbot.experts.run_config import policy_env_config

    return _apply_sets({"env": policy_env_config(policy)}, assignments)["env"]


def _urma(spec: str):
    from genbot.policy.student import URMAPolicy
    from genbot.zoo import resolve

    return URMAPolicy(resolve(spec))


def cmd_evaluate(args: argparse.Namespace) -> None:
    from rich.table import Table

    from genbot.experts.evaluate import evaluate
    from genbot.io import atomic_write_json

    res = _stage_resources(args).resolved()
    policy = _policy(args.policy, res.device)
    env_config = _policy_env(policy, args.set)
    runs = [evaluate(policy, _robot(r, args), r, num_envs=args.envs, backend=res.backend, device=res.device, seed=args.seed,
                     env_config=env_config) for r in args.robots]
    results = [r.summary() for r in runs]
    table = Table(title=f"evaluation of {args.policy} (curriculum 1, {args.envs} envs, up to 1000 steps)")
    for col in ("robot", "mean return", "std", "mean length", "fell", "xy error (m/s)"):
        table.add_column(col)
    for r in results:
        table.add_row(r["robot"], f"{r['mean_return']:.2f}", f"{r['std_return']:.2f}", f"{r['mean_length']:.0f}",
                      f"{r['fall_fraction']:.0%}", f"{r['xy_tracking_error']:.3f}")
    _console().print(table)
    if args.json:
        atomic_write_json(args.json, {"policy": str(args.policy), "results": [{**r.summary(), "config": r.config} for r in runs]})


def cmd_collect(args: argparse.Namespace) -> None:
    from genbot.data.config import CollectConfig
    from genbot.data.demos import bytes_per_sample, collect, validate

    res = _stage_resources(args).resolved()
    policy = _policy(args.expert, res.device)
    source = args.robot or policy.robot
    if not source:
        raise GenbotError(f"--robot: {args.expert} does not name its robot; pass --robot")
    robot = _robot(source, args)
    out = args.out or Path("runs") / "demos" / f"{_slug(source)}.h5"
    cfg = CollectConfig(steps=args.steps, num_envs=args.envs, float16=args.float16, compression=args.compression,
                        backend=res.backend, device=res.device)
    console = _console()
    with _progress(console, "collect") as progress:
        task = progress.add_task("steps", total=args.steps, status="")
        collect(policy, robot, out, cfg, source, on_block=lambda step: progress.update(task, completed=step), overwrite=args.overwrite,
                env_config=_policy_env(policy, args.set))
    info = validate(out)
    sizes = bytes_per_sample(robot.description.num_joints, 2 if args.float16 else 4)
    console.print(f"{out}: {info}; bytes per sample {sizes['genbot']} (paper layout {sizes['paper']}); file {out.stat().st_size} bytes")


def cmd_validate_data(args: argparse.Namespace) -> None:
    from genbot.data.demos import validate

    for path in args.files:
        print(f"{path}: ok {validate(path)}")


def cmd_experts(args: argparse.Namespace) -> None:
    from rich.table import Table

    from genbot.experts.fanout import run_experts
    from genbot.generate.splits import select

    ids = [r.id for r in select(args.robots)]
    console = _console()
    console.print(f"{len(ids)} robots, executor {args.executor or 'local'}, preset {args.preset} -> {args.out}")
    with _progress(console, "experts") as progress:
        task = progress.add_task("robots", total=len(ids), status="")
        rows = run_experts(
            ids, args.out, args.preset, _stage_resources(args), iterations=args.iterations, num_envs=args.envs,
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

    policy = _policy(args.policy, "cpu")
    out = play(policy, _robot(args.robot, args), args.video, steps=args.steps, curriculum=args.curriculum,
               env_config=_policy_env(policy, args.set))
    print(f"video: {out}")


def cmd_distill(args: argparse.Namespace) -> None:
    files = sorted(args.data.glob("*.h5")) if args.data.is_dir() else []
    if not files:  # checked before torch loads (seconds)
        raise GenbotError(f"--data {args.data}: no .h5 demonstration files there")
    import h5py

    from genbot.distill.config import DistillConfig
    from genbot.distill.train import distill
    from genbot.generate.splits import select

    if args.robots:
        wanted = {r.id for r in select(args.robots)}
        chosen = []
        for path in files:
            with h5py.File(path, "r") as f:
                robot = str(f.attrs.get("robot", ""))
            if _slug(robot).replace("_", "/", 1) in wanted:
                chosen.append(path)
        files = chosen
        if not files:
            raise GenbotError(f"--robots {args.robots}: none of the files in {args.data} belong to that selection")
    cfg = DistillConfig(mode=args.mode, epochs=args.epochs, batch_size=args.batch_size, buffer_slices=args.buffer_slices,
                        repeat=args.repeat, weight_decay=args.weight_decay, learning_rate=args.lr)
    console = _console()
    console.print(f"distilling {len(files)} robots ({cfg.mode}, {cfg.epochs} epochs) -> {args.out}")
    with _progress(console, "distill") as progress:
        task = progress.add_task("updates", total=None, status="")
        metrics = distill(files, args.out, cfg, device=_stage_resources(args).resolved().device, resume=args.resume, threads=args.threads,
                          on_step=lambda row: progress.update(task, completed=row["step"], status=f"epoch {row['epoch']} loss {row['loss']:.4f}"))
    best = metrics["best_val_loss"]  # None on the ranks of a DDP run that do not validate
    console.print(f"best validation loss {'-' if best is None else f'{best:.5f}'}; checkpoints in {args.out}")


def cmd_distill_online(args: argparse.Namespace) -> None:
    from genbot.distill.config import DaggerConfig
    from genbot.distill.online import dagger
    from genbot.policy.config import URMA_PRESETS

    policies = [_policy(spec, "cpu") for spec in args.experts]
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
    console = _console()
    console.print(f"online distillation (DAgger) of {len(names)} experts, {cfg.rounds} rounds -> {args.out}")
    with _progress(console, "dagger") as progress:
        task = progress.add_task("rounds", total=cfg.rounds, status="")

        def update(row: dict) -> None:
            val = f"  val return {row['val_return']:.2f}" if "val_return" in row else ""
            progress.update(task, completed=row["round"] + 1, status=f"beta {row['beta']:.2f} loss {row['loss']:.4f}{val}")

        metrics = dagger([(n, _robot(n)) for n in names], policies, args.out, cfg, on_round=update,
                         init=init_file)
    console.print(f"best validation return {metrics['best_val_return']:.2f} in {metrics['wall_seconds']:.0f} s; student {args.out / 'best.pt'}")


def cmd_export(args: argparse.Namespace) -> None:
    from genbot.policy.export import export_onnx

    print(f"onnx: {export_onnx(_urma(args.policy).model, args.onnx)}")


def cmd_study(args: argparse.Namespace) -> None:
    from genbot.study.plan import CountPlan, load_plan
    from genbot.study.runner import run_study

    plan = load_plan(args.plan)
    console = _console()
    if args.estimate:
        return _estimate(plan, args)
    if isinstance(plan, CountPlan):
        return _count_study(plan, args, console)
    if args.from_zoo or args.max_experts is not None or args.max_students is not None or args.experts_only or args.transfer:
        raise GenbotError(f"plan {plan.name}: --from-zoo, --max-experts, --max-students, --experts-only and --transfer are for count "
                          "plans (cpu-quadruped)")
    out = args.out or Path("runs/study")
    summary = run_study(plan, out, plan.resources.override(**_cli_resources(args)), log=console.print)
    for point in summary["points"]:
        console.print(f"  {point['curve']:3s} x={point['x']:<6g} return {point['mean_return']:.2f} +- {point['std_return']:.2f}")
    console.print(f"figure {out / 'scaling.png'}, report {out / 'report.md'}, points {out / 'points.csv'}")


def _estimate(plan, args: argparse.Namespace) -> None:
    from genbot.io import atomic_write_json
    from genbot.study.estimate import estimate, measured_rates, paper_rates, table
    from genbot.study.plan import CountPlan

    if isinstance(plan, CountPlan):
        raise GenbotError(f"plan {plan.name}: --estimate is for curve plans (paper, tiny or a plan file); a count plan's cost is its zoo")
    rates = measured_rates(args.gpu_check) if args.gpu_check else paper_rates()
    result = estimate(plan, rates, args.gpus)
    print(table(result))
    if args.json:
        atomic_write_json(args.json, result)


def _count_study(plan, args: argparse.Namespace, console) -> None:
    from genbot.io import output_dir
    from genbot.study.campaign import run_campaign
    from genbot.zoo import check_root

    out = output_dir(args.out or Path("results") / plan.name, "--out")
    work = output_dir(args.work or Path("runs") / plan.name, "--work")
    for file in args.transfer or ():
        if not Path(file).is_file():
            raise GenbotError(f"--transfer {file}: no such robot file (expected a URDF or MJCF)")
    summary = run_campaign(plan, out, check_root(args.zoo), work, from_zoo=args.from_zoo, max_experts=args.max_experts,
                           max_students=args.max_students, experts_only=args.experts_only,
                           resources=plan.resources.override(**_cli_resources(args)), log=console.print,
                           transfer_robots=tuple(Path(f) for f in args.transfer or ()))
    if args.experts_only:
        return
    for point in summary["points"]:
        console.print(f"  {point['count']:3d} robots ({point['seeds']} seeds): test return {point['mean_return']:.2f} "
                      f"+- {point['seed_std']:.2f} (zero action {summary['zero_action'] or float('nan'):.2f})")
    console.print(f"verdict: {summary['verdict']}")
    console.print(f"figure {out / 'scaling.png'}, report {out / 'report.md'}, points {out / 'points.csv'}")


def cmd_transfer(args: argparse.Namespace) -> None:
    from genbot.deploy.transfer import GO2_KNEE_PRESET, transfer
    from genbot.generate.importer import parse_assignments

    policy = _policy(args.policy, "cpu")
    robot = _robot(args.robot, args)
    configs = [parse_assignments(args.limit_joint, "--limit-joint")] if args.limit_joint else [{}]
    if args.preset == "go2-knees":
        configs = [{}] + list(GO2_KNEE_PRESET)
    rows = []
    for limits in configs:
        r = transfer(policy, robot, args.robot, max_speed=args.max_speed, limits=limits, num_envs=args.envs)
        rows.append({"limits": limits, **r.summary()})
        label = ", ".join(f"{k}={v:g}" for k, v in limits.items()) or "unrestricted"
        print(f"{label:32s} return {r.mean_return:6.2f}  length {r.mean_length:6.0f}  fell {r.fall_fraction:4.0%}  xy error {r.xy_tracking_error:.3f}")
    if args.json:
        from genbot.io import atomic_write_json

        atomic_write_json(args.json, {"policy": str(args.policy), "robot": args.robot, "max_speed": args.max_speed, "results": rows})


def cmd_gallery(args: argparse.Namespace) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from genbot.analysis.gallery import gallery
    from genbot.generate.splits import select

    ids = [r.id for r in select(args.robots)]
    console = _console()
    with _progress(console, "gallery") as progress:
        task = progress.add_task("robots", total=len(ids), status="")
        result = gallery(ids, args.out, jobs=args.jobs, on_done=lambda row: progress.advance(task))
    console.print(f"{result['robots']} robots: {args.out / 'index.html'}; sheets {', '.join(str(args.out / s) for s in result['sheets'].values())}")


def cmd_view(args: argparse.Namespace) -> None:
    from genbot.analysis.viewer import PolicyViewer

    policy = _policy(args.policy, "cpu") if args.policy else None
    viewer = PolicyViewer(_robot(args.robot, args), args.robot, policy, host=args.host, port=args.port, curriculum=args.curriculum)
    print(f"genbot view: {args.robot} at {viewer.url} (Ctrl-C to stop)", flush=True)
    viewer.run(args.seconds)


def cmd_latents(args: argparse.Namespace) -> None:
    from genbot.analysis.latents import METHODS, analyse
    from genbot.generate.splits import select
    from genbot.generate.variants import parse_id

    policy = _urma(args.policy)
    refs = select(args.robots)
    ids = [r.id for r in refs]
    robots = [_robot(i) for i in ids]
    variants = [parse_id(i) for i in ids]
    methods = tuple(args.methods.split(",")) if args.methods else METHODS
    paths = analyse(policy.model, robots, ids, [v.robot_class for v in variants], [v.knees for v in variants], args.out, methods)
    print("\n".join(str(p) for p in paths))


def cmd_deploy_sim(args: argparse.Namespace) -> None:
    import numpy as np

    from genbot.deploy.loop import ControlLoop, SimulatedRobot
    from genbot.policy.export import OnnxPolicyRunner

    robot = _robot(args.robot, args)
    sim = SimulatedRobot(robot)
    loop = ControlLoop(sim, OnnxPolicyRunner(args.onnx), robot, max_speed=args.max_speed)
    command = np.array([args.vx, 0.0, 0.0])
    report = loop.run(args.seconds, lambda t: command, realtime=not args.fast)
    print(json.dumps({**report.summary(), "final_trunk_height": sim.trunk_height}))


def cmd_pipeline(args: argparse.Namespace) -> None:
    """The main job on the zoo's pretrained experts: distil a student, evaluate it on held-out
    quadrupeds beside the zero-action baseline, export it to ONNX, plot its latents and run it in
    the 50 Hz deployment loop on a robot it never saw."""
    import numpy as np

    from genbot.analysis.latents import analyse
    from genbot.deploy.loop import ControlLoop, SimulatedRobot
    from genbot.generate.variants import parse_id
    from genbot.policy.export import OnnxPolicyRunner
    from genbot.study.campaign import run_campaign
    from genbot.study.plan import PIPELINE_ROBOTS, CountPlan, load_plan
    from genbot.zoo import check_root

    out, console, plan = args.out, _console(), load_plan(args.plan)
    if not isinstance(plan, CountPlan):
        raise GenbotError(f"--plan {args.plan}: the main job takes a count plan (pipeline, cpu-quadruped or a JSON file with counts)")
    root = check_root(args.zoo, must_exist=True)
    console.print(f"[bold]GenBot pipeline[/]: a student distilled from up to {PIPELINE_ROBOTS} pretrained experts of {root} -> {out}")
    summary = run_campaign(plan, out / "study", root, out / "work", max_experts=0, resources=plan.resources.override(**_cli_resources(args)),
                           log=console.print, student_root=out / "zoo", max_pool=PIPELINE_ROBOTS)
    if not summary["students"]:
        raise GenbotError(f"--zoo {root}: no expert of the plan's draw at or above the gate {plan.gate:g} "
                          "(`genbot study cpu-quadruped --max-experts 1` trains the next one: a first pass is about an hour on 2 cores)")
    student = summary["students"][0]
    entry_folder = out / "zoo" / student["student"]
    policy = _urma(str(entry_folder / "urma.safetensors"))
    tests = [r["robot"] for r in summary["per_robot"]]
    ids = sorted(set(tests) | set(student["robots"]))
    variants = [parse_id(i) for i in ids]
    figures = analyse(policy.model, [_robot(i) for i in ids], ids, [v.robot_class for v in variants], [v.knees for v in variants],
                      out / "latents", ("pca", "tsne"))
    onnx_path = entry_folder / "urma.onnx"
    robot = _robot(tests[0])
    sim = SimulatedRobot(robot)
    loop = ControlLoop(sim, OnnxPolicyRunner(onnx_path), robot, max_speed=0.8)
    report = loop.run(4.0, lambda t: np.array([0.5, 0.0, 0.0]))
    console.print(f"deployment loop (ONNX, simulated {tests[0]}, 4 s at 50 Hz, 0.5 m/s forward): "
                  f"{json.dumps({**report.summary(), 'final_trunk_height': round(sim.trunk_height, 3)})}")
    console.print(f"student on its {len(student['robots'])} training robot(s) ({', '.join(student['robots'])}): {student['own_mean']:.2f} "
                  f"of 60, {student['own_ratio']:.2f}x their experts ({student['own_experts_mean']:.2f})")
    zero = summary["zero_action"]
    console.print(f"[bold]student on {len(tests)} held-out quadrupeds it never saw: {student['test_mean']:.2f} of 60, "
                  f"{student['test_mean'] - zero:+.2f} over the zero-action baseline (nominal pose: {zero:.2f})[/]")
    column = f"n{student['count']}"
    for row in summary["per_robot"]:
        console.print(f"  {row['robot']} ({row['knees']} knees, limit {row['limit']}, {row['geometry']}): student "
                      f"{row[column]:.2f}, zero action {row['zero_action']:.2f}")
    console.print(f"[bold]done[/]. report {out / 'study' / 'report.md'}; ONNX policy {onnx_path}; latents {figures[0].parent}")


def cmd_zoo_list(args: argparse.Namespace) -> None:
    from rich.table import Table

    from genbot.zoo import check_root, entries

    rows = entries(check_root(args.zoo, must_exist=True))
    if args.json:
        print(json.dumps([{"id": e.id, **{k: v for k, v in e.data.items() if k != "config"}} for e in rows], indent=1))
        return
    table = Table(title=f"zoo {args.zoo}: {len(rows)} entries")
    for col in ("id", "robot(s)", "return (paper protocol)", "fell", "iterations", "env steps", "dtype"):
        table.add_column(col)
    for e in rows:
        ev = e.data.get("evaluation") or {}
        score = f"{ev['mean_return']:.2f} +- {ev['stderr']:.2f}" if "mean_return" in ev else ""
        fell = f"{ev['fall_fraction']:.0%}" if "fall_fraction" in ev else ""
        robots = f"{len(e.data['robots'])} robots" if e.kind == "student" else e.data["robot"]
        steps = f"{e.data['env_steps']:.3g}" if "env_steps" in e.data else ""
        done = f"{e.data['iterations']} of {e.data['target_iterations']}" if e.kind == "unfinished" else str(e.data.get("iterations", ""))
        table.add_row(e.id, robots, score, fell, done, steps, e.data.get("dtype", ""))
    _console().print(table)


def cmd_zoo_show(args: argparse.Namespace) -> None:
    from genbot.zoo import check_root, get

    print(json.dumps(get(args.id, check_root(args.zoo, must_exist=True)).data, indent=1))


def cmd_zoo_verify(args: argparse.Namespace) -> None:
    from genbot.zoo import check_root, verify

    results = verify(check_root(args.zoo, must_exist=True))
    for entry_id, status in results:
        print(f"{entry_id}: {status}")
    bad = [r for r in results if r[1] != "ok"]
    if bad:
        raise GenbotError(f"zoo {args.zoo}: {len(bad)} of {len(results)} entries failed verification ({bad[0][0]}: {bad[0][1]})")
    print(f"zoo {args.zoo}: all {len(results)} entries ok")


def cmd_zoo_add_expert(args: argparse.Namespace) -> None:
    from genbot.zoo import add_expert

    for run in args.runs:
        e = add_expert(run, args.zoo, dtype=args.dtype, replace=args.replace, training_state=args.training_state)
        ev = e.data["evaluation"]
        print(f"{e.id}: {ev['mean_return']:.2f} +- {ev['stderr']:.2f} ({ev['fall_fraction']:.0%} fell) -> {e.folder}")


def cmd_zoo_add_unfinished(args: argparse.Namespace) -> None:
    from genbot.zoo.store import add_unfinished

    for run in args.runs:
        e = add_unfinished(run, args.zoo)
        print(f"{e.id}: {e.data['iterations']} of {e.data['target_iterations']} iterations kept -> {e.folder}"
              + (f" (supersedes {e.data['superseded']}, removed)" if "superseded" in e.data else ""))


def cmd_zoo_add_student(args: argparse.Namespace) -> None:
    from genbot.zoo import add_student

    e = add_student(args.run, args.name, args.zoo, dtype=args.dtype, replace=args.replace)
    print(f"{e.id}: {len(e.data['robots'])} training robots -> {e.folder}")


class _DefaultsHelp(argparse.HelpFormatter):
    """Subcommand help that shows each option's default, unless the help text already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.option_strings and action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text


def _add_robot_file_args(p: argparse.ArgumentParser) -> None:
    """Import options for a robot given as a URDF/MJCF file (ignored for GenBot ids)."""
    g = p.add_argument_group("robot file import")
    g.add_argument("--feet", help="comma-separated foot link names (default: lowest leaf links)")
    g.add_argument("--nominal", help="NAME=ANGLE,... (default: the class's nominal rules)")
    g.add_argument("--class", dest="robot_class", choices=CLASSES, help="the robot's class (default: from its foot count)")
    g.add_argument("--max-velocity", type=POSITIVE_FLOAT, help="joint velocity limit for MJCF files that carry none (rad/s)")
    g.add_argument("--max-torque", type=POSITIVE_FLOAT, help="torque limit for MJCF joints with no actuator or force range (N m)")


def _add_resource_args(p: argparse.ArgumentParser, backend: bool = True, envs_default: int | None = None) -> None:
    """Where a command's work runs (`genbot.resources`): unset options leave the plan's or the
    defaults (this process, the CPU)."""
    g = p.add_argument_group("where it runs")
    if backend:
        g.add_argument("--backend", choices=BACKENDS, help="physics backend (default: the preset's, else cpu)")
    g.add_argument("--device", help="cpu or cuda[:N] (default: cuda:0 for warp or a GPU request, else cpu)")
    g.add_argument("--executor", choices=EXECUTORS, help="local (this machine) or ray (default: local)")
    g.add_argument("--address", help="Ray cluster address (default: start Ray on this machine)")
    g.add_argument("--workers", type=POSITIVE,
                   help="local executor: tasks in parallel, the cores split over them (default: the plan's, else 1)")
    g.add_argument("--gpus-per-task", type=NONNEGATIVE_FLOAT, help="Ray: the GPU fraction each task asks for (default: 0)")
    g.add_argument("--retries", type=COUNT, help="Ray: reruns of a task whose worker died (default: 2)")
    if envs_default is not None:
        g.add_argument("--envs", type=POSITIVE, default=envs_default, help="parallel envs")


def _cli_resources(args: argparse.Namespace) -> dict[str, Any]:
    """The resource options the user gave (None where not), as StageResources fields."""
    return {"backend": getattr(args, "backend", None), "device": args.device, "executor": args.executor, "address": args.address,
            "workers": args.workers, "gpus": args.gpus_per_task, "retries": args.retries}


def _stage_resources(args: argparse.Namespace) -> StageResources:
    return replace(StageResources(), **{k: v for k, v in _cli_resources(args).items() if v is not None})


def _add_sim_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKENDS, help="physics backend (default: the preset's)")
    p.add_argument("--device", help="torch/warp device, e.g. cuda:0 (default: cuda:0 for warp, else cpu)")
    p.add_argument("--envs", type=POSITIVE, help="parallel envs (default: the preset's)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="genbot", description="GenBot: cross-embodiment robot learning")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("generate", help="build GenBot-1K (MJCF + URDF + metadata) into a folder")
    p.add_argument("out", type=Path)
    p.add_argument("--jobs", type=POSITIVE, default=None, help="worker processes (default: all cores)")
    p.add_argument("--classes", help="comma-separated subset of humanoid,quadruped,hexapod")
    p.add_argument("--ids", help="comma-separated robot ids instead of whole classes")
    p.add_argument("--quiet", action="store_true", help="no progress bar when not on a terminal")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("stats", help="dataset statistics figure (paper Fig. 3) and summary table")
    p.add_argument("out", type=Path)
    p.add_argument("--png", type=Path, help="figure path (default OUT/stats.png)")
    p.set_defaults(func=cmd_stats)

    p = sub.add_parser("describe", help="descriptors of a GenBot id, URDF or MJCF")
    p.add_argument("robot", help="CLASS/INDEX, path/to/robot.urdf or path/to/robot.xml")
    _add_robot_file_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_describe)

    p = sub.add_parser("split", help="print the robots of a selection, e.g. quadruped:train@0.2 or all:test")
    p.add_argument("spec")
    p.add_argument("--seed", type=COUNT, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_split)

    p = sub.add_parser("train-expert", help="train one robot's PPO expert (rsl-rl)")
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
    _add_sim_args(p)
    _add_robot_file_args(p)
    p.set_defaults(func=cmd_train_expert)

    p = sub.add_parser("evaluate", help="the paper's evaluation protocol for a policy on robots")
    p.add_argument("policy", help="zoo id (zoo:expert/quadruped/0011), checkpoint, run folder or weights file")
    p.add_argument("robots", nargs="+")
    p.add_argument("--json", type=Path, help="write the results here")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="an env field on top of the policy's run config, e.g. env.randomization.push_probability=0 (repeatable)")
    p.add_argument("--seed", type=COUNT, default=EvalProtocol.seed)
    _add_resource_args(p, envs_default=EvalProtocol.num_envs)
    _add_robot_file_args(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("collect", help="roll out an expert and write its demonstrations (HDF5)")
    p.add_argument("expert", help="zoo id, expert checkpoint, run folder or actor file")
    p.add_argument("--robot", help="robot (default: the one the expert was trained on)")
    p.add_argument("--steps", type=POSITIVE, default=CollectConfig.steps)
    p.add_argument("--out", type=Path, help="file (default runs/demos/<robot>.h5)")
    p.add_argument("--float16", action="store_true")
    p.add_argument("--compression", choices=("gzip", "lzf"))
    p.add_argument("--overwrite", action="store_true", help="replace an existing file recorded with other settings")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="an env field on top of the expert's run config (repeatable)")
    _add_resource_args(p, envs_default=CollectConfig.num_envs)
    _add_robot_file_args(p)
    p.set_defaults(func=cmd_collect)

    p = sub.add_parser("validate-data", help="check demonstration files")
    p.add_argument("files", nargs="+", type=Path)
    p.set_defaults(func=cmd_validate_data)

    p = sub.add_parser("experts", help="train experts for many robots (local pool or Ray)")
    p.add_argument("--robots", required=True, help="selection, e.g. quadruped:train, all:train@0.2, ids")
    p.add_argument("--out", type=Path, default=Path("runs/experts"))
    p.add_argument("--preset", default="cpu")
    p.add_argument("--iterations", type=COUNT)
    _add_resource_args(p)
    p.add_argument("--envs", type=POSITIVE, help="parallel envs (default: the preset's)")
    p.set_defaults(func=cmd_experts)

    p = sub.add_parser("distill", help="distill demonstrations into one URMA policy")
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
    p.add_argument("--resume", action="store_true")
    p.add_argument("--threads", type=POSITIVE, default=1,
                   help="torch threads on the CPU (default: 1, faster than 2 on a passive OpenMP pool: genbot.cpu_threads)")
    _add_resource_args(p, backend=False)
    p.set_defaults(func=cmd_distill)

    p = sub.add_parser("distill-online", help="distil experts into one URMA by DAgger (the student drives, experts label)")
    p.add_argument("experts", nargs="+", help="zoo ids or expert run folders, one per training robot")
    p.add_argument("--out", type=Path, default=Path("runs/urma_online"))
    p.add_argument("--rounds", type=POSITIVE, default=DaggerConfig.rounds)
    p.add_argument("--envs", type=POSITIVE, default=DaggerConfig.num_envs)
    p.add_argument("--steps-per-round", type=POSITIVE, default=DaggerConfig.steps_per_round)
    p.add_argument("--beta-rounds", type=COUNT,
                   help=f"rounds over which the expert's share of driving falls to 0 (default: {DaggerConfig.beta_rounds}, 0 with --init)")
    p.add_argument("--passes", type=POSITIVE_FLOAT, default=DaggerConfig.passes, help="gradient samples per round / new samples")
    p.add_argument("--lr", type=POSITIVE_FLOAT, default=DaggerConfig.learning_rate)
    p.add_argument("--eval-every", type=POSITIVE, default=DaggerConfig.eval_every)
    p.add_argument("--model", choices=tuple(URMA_PRESETS),
                   help="student size (genbot.policy.config.URMA_PRESETS; default: paper, or the warm start's)")
    p.add_argument("--init", metavar="STUDENT",
                   help="warm start: a zoo student id or URMA checkpoint (e.g. offline cloning's best.pt); the student drives from round 0")
    p.add_argument("--seed", type=COUNT, default=DaggerConfig.seed)
    p.set_defaults(func=cmd_distill_online)

    p = sub.add_parser("export", help="export a URMA checkpoint to ONNX (any joint count)")
    p.add_argument("policy", help="zoo id, URMA checkpoint, run folder or weights file")
    p.add_argument("--onnx", type=Path, required=True)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("study", help="run a scaling-study plan end to end (resumable)")
    p.add_argument("plan", help="paper, tiny, cpu-quadruped, or a plan JSON file")
    p.add_argument("--out", type=Path, help="report folder (default: runs/study; count plans: results/PLAN)")
    _add_resource_args(p)
    q = p.add_argument_group("count plans (cpu-quadruped): built up on a zoo")
    q.add_argument("--zoo", type=Path, help="zoo folder the experts and students are read from and added to (default: $GENBOT_ZOO or the repository's zoo/)")
    q.add_argument("--work", type=Path, help="scratch folder for runs, demonstrations and students (default: runs/PLAN)")
    q.add_argument("--from-zoo", action="store_true", help="no training, no evaluation: rebuild the report from the zoo alone")
    q.add_argument("--max-experts", type=COUNT, help="train at most N experts this time: second chances first, then missing ones, a first pass below the gate "
                   "on to its second chance at once (0: none; default: all). SIGTERM or Ctrl-C keeps the running ones in the zoo as unfinished")
    q.add_argument("--max-students", type=COUNT,
                   help="train at most N missing students this time, seed 0 of every count first (0: none; default: all)")
    q.add_argument("--experts-only", action="store_true", help="stop after the experts and the gate")
    q.add_argument("--transfer", action="append", metavar="ROBOT_FILE",
                   help="a URDF/MJCF the largest student is evaluated on zero-shot and filmed for the report (repeatable)")
    q = p.add_argument_group("cost, before anything runs")
    q.add_argument("--estimate", action="store_true", help="print GPU-hours per stage and the wall clock on --gpus GPUs; run nothing")
    q.add_argument("--gpus", type=POSITIVE, default=1, help="GPUs the estimate spreads the work over")
    q.add_argument("--gpu-check", type=Path, help="rates from benchmarks/gpu_check.sh's gpu_check.json (default: the paper's anchors)")
    q.add_argument("--json", type=Path, help="also write the estimate here")
    p.set_defaults(func=cmd_study)

    p = sub.add_parser("transfer", help="zero-shot evaluation of a policy on a URDF/MJCF robot")
    p.add_argument("policy", help="zoo id, checkpoint, run folder or weights file")
    p.add_argument("--robot", required=True, help="URDF, MJCF or CLASS/INDEX")
    _add_robot_file_args(p)
    p.add_argument("--max-speed", type=POSITIVE_FLOAT, help="cap on every velocity command component (paper: Go2 0.8, H1 0.5)")
    p.add_argument("--limit-joint", help="NAME=FRACTION,...: restrict joints to a fraction of their range")
    p.add_argument("--preset", choices=("go2-knees",), help="the paper's 12 Go2 knee configurations")
    p.add_argument("--envs", type=POSITIVE, default=256)
    p.add_argument("--json", type=Path)
    p.set_defaults(func=cmd_transfer)

    p = sub.add_parser("gallery", help="thumbnails of many robots: a contact sheet per class and an index.html grid")
    p.add_argument("out", type=Path)
    p.add_argument("--robots", default="all", help="selection (default: all 1,012 robots)")
    p.add_argument("--jobs", type=POSITIVE, help="render processes (default: all cores)")
    p.set_defaults(func=cmd_gallery)

    p = sub.add_parser("view", help="a browser viewer: the robot at its nominal pose, or driven by a policy with command sliders")
    p.add_argument("robot", help="CLASS/INDEX, URDF or MJCF")
    p.add_argument("--policy", help="zoo id, checkpoint, run folder or weights file (default: hold the nominal pose)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0 to reach it from other machines)")
    p.add_argument("--port", type=COUNT, default=8080, help="port (0: any free one)")
    p.add_argument("--curriculum", type=UNIT_INTERVAL, default=0.0, help="randomisation level (0: none, no pushes)")
    p.add_argument("--seconds", type=POSITIVE_FLOAT, help="stop after this long (default: run until Ctrl-C)")
    _add_robot_file_args(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("latents", help="t-SNE/PCA/UMAP of a URMA's action and joint-description latents")
    p.add_argument("policy", help="zoo id, checkpoint, run folder or weights file")
    p.add_argument("--robots", default="all", help="selection (default: all 1,012 robots)")
    p.add_argument("--out", type=Path, default=Path("runs/latents"))
    p.add_argument("--methods", help="comma-separated subset of tsne,pca,umap")
    p.set_defaults(func=cmd_latents)

    p = sub.add_parser("deploy-sim", help="the 50 Hz ONNX control loop against a simulated robot")
    p.add_argument("onnx", type=Path)
    p.add_argument("robot")
    p.add_argument("--seconds", type=POSITIVE_FLOAT, default=5.0)
    p.add_argument("--vx", type=FINITE, default=0.5)
    p.add_argument("--max-speed", type=POSITIVE_FLOAT)
    p.add_argument("--fast", action="store_true", help="do not wait for real time")
    _add_robot_file_args(p)
    p.set_defaults(func=cmd_deploy_sim)

    p = sub.add_parser("pipeline", help="the main job: a student from the zoo's experts, held-out evaluation, ONNX, latents, deployment")
    p.add_argument("--out", type=Path, default=Path("runs/pipeline"))
    p.add_argument("--zoo", type=Path, help="zoo with the pretrained experts (default: $GENBOT_ZOO or the repository's zoo/)")
    p.add_argument("--plan", default="pipeline", help="the count plan whose schedule and test robots it uses")
    _add_resource_args(p)
    p.set_defaults(func=cmd_pipeline)

    p = sub.add_parser("zoo", help="the model zoo: pretrained experts and students kept in the repository")
    zoo = p.add_subparsers(dest="zoo_command", required=True)
    from genbot.zoo.store import default_root

    def zoo_parser(name: str, help: str) -> argparse.ArgumentParser:
        q = zoo.add_parser(name, help=help)
        q.add_argument("--zoo", type=Path, default=default_root(), help="zoo folder (default: $GENBOT_ZOO or the repository's zoo/)")
        return q

    q = zoo_parser("list", "every entry with its return under the paper's protocol")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_zoo_list)
    q = zoo_parser("show", "one entry's manifest (config, evaluation, hashes)")
    q.add_argument("id", help="e.g. expert/quadruped/0011 or zoo:expert/quadruped/0011")
    q.set_defaults(func=cmd_zoo_show)
    q = zoo_parser("verify", "check every file's sha256 and that each entry loads and fits its robots")
    q.set_defaults(func=cmd_zoo_verify)
    q = zoo_parser("add-expert", "store finished expert runs (actor as safetensors, evaluated from the stored file)")
    q.add_argument("runs", nargs="+", type=Path, help="expert run folders")
    q.add_argument("--dtype", default="float16", choices=("float16", "float32"))
    q.add_argument("--replace", action="store_true", help="overwrite an existing entry")
    q.add_argument("--training-state", action="store_true",
                   help="also keep the full PPO state (about 5 MB), so that a study can continue this expert's training on another machine")
    q.set_defaults(func=cmd_zoo_add_expert)
    q = zoo_parser("add-unfinished", "keep stopped expert runs' training state, so that a study on any machine continues them")
    q.add_argument("runs", nargs="+", type=Path, help="expert run folders stopped before their last iteration")
    q.set_defaults(func=cmd_zoo_add_unfinished)
    q = zoo_parser("add-student", "store a distilled student (safetensors + ONNX)")
    q.add_argument("run", type=Path, help="distillation folder (with best.pt)")
    q.add_argument("--name", required=True, help="entry name, e.g. quadruped-24")
    q.add_argument("--dtype", default="float16", choices=("float16", "float32"))
    q.add_argument("--replace", action="store_true")
    q.set_defaults(func=cmd_zoo_add_student)

    p = sub.add_parser("play", help="render a policy rollout to MP4 (headless: MUJOCO_GL=egl)")
    p.add_argument("policy", help="zoo id, checkpoint, run folder or weights file")
    p.add_argument("robot")
    p.add_argument("--video", type=Path, required=True)
    p.add_argument("--steps", type=POSITIVE, default=500)
    p.add_argument("--curriculum", type=UNIT_INTERVAL, default=0.0, help="randomisation level of the rollout")
    p.add_argument("--set", action="append", metavar="PATH=JSON", help="an env field on top of the policy's run config (repeatable)")
    _add_robot_file_args(p)
    p.set_defaults(func=cmd_play)
    for command in [*sub.choices.values(), *zoo.choices.values()]:
        command.formatter_class = _DefaultsHelp
    return parser


OUTPUT_FILES = ("json", "onnx", "video", "png")
"""Options that name a file a command writes at its end: checked before it starts any work."""
OUTPUT_FOLDERS = ("out", "work")
"""Options that name a folder a command writes into (`collect --out` names a file; `generate OUT`
checks its own, and `stats OUT` reads one)."""


SHIPPABLE = ("evaluate", "collect", "distill")
"""Commands that `--executor ray` runs as one Ray task (on a cluster's GPU node, say)."""


def _check_outputs(args: argparse.Namespace) -> None:
    from genbot.io import output_dir, output_file

    if args.command in SHIPPABLE:
        _stage_resources(args).check(steps_envs=args.command != "distill")

    for name in OUTPUT_FILES:
        value = getattr(args, name, None)
        if isinstance(value, Path):
            output_file(value, f"--{name}")
    for name in OUTPUT_FOLDERS:
        value = getattr(args, name, None)
        if isinstance(value, Path) and args.command not in ("generate", "stats"):
            (output_file if args.command == "collect" else output_dir)(value, f"--{name}")


@dataclass(frozen=True)
class RemoteCommand:
    cwd: str
    argv: tuple[str, ...]


def run_remote(command: RemoteCommand) -> dict[str, Any]:
    """A command run in a Ray worker, in the caller's folder, with its output kept for the caller."""
    import contextlib
    import io

    os.chdir(command.cwd)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([*command.argv, "--executor", "local"])
    return {"status": "done" if code == 0 else f"failed: exit {code}", "code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


def _on_ray(args: argparse.Namespace, argv: list[str]) -> int:
    from genbot.tasks import run_tasks

    row = run_tasks(run_remote, [RemoteCommand(os.getcwd(), tuple(argv))], _stage_resources(args), lambda c: {})[0]
    print(row.get("stdout", ""), end="")
    print(row.get("stderr", ""), end="", file=sys.stderr)
    if "code" not in row:  # the task never ran to an exit code (its worker died, retries spent)
        raise GenbotError(f"--executor ray: the {args.command} task {row['status']}")
    return row["code"]


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], None] = args.func
    try:
        _check_outputs(args)
        if args.command in SHIPPABLE and args.executor == "ray":
            return _on_ray(args, argv)
        func(args)
    except GenbotError as e:
        print(f"genbot: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`genbot split ... | head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as e:  # a path the checks up front could not foresee (a full disk, a file that vanished)
        where = f"{e.filename}: " if e.filename else ""
        print(f"genbot: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("genbot: interrupted; finished work is kept and a rerun resumes", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
