"""The study: a scaling-study plan end to end (or its cost estimate), and the main job on the zoo's
pretrained experts."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from genbot.cli.args import COUNT, POSITIVE, add_resource_args, cli_resources, command
from genbot.cli.console import rich_console
from genbot.cli.inputs import robot_from, urma_from
from genbot.errors import GenbotError


def cmd_study(args: argparse.Namespace) -> None:
    from genbot.study.plan import CountPlan, load_plan
    from genbot.study.runner import run_study

    plan = load_plan(args.plan)
    console = rich_console()
    if args.estimate:
        return _estimate(plan, args)
    if isinstance(plan, CountPlan):
        return _count_study(plan, args, console)
    if args.from_zoo or args.max_experts is not None or args.max_students is not None or args.experts_only or args.transfer:
        raise GenbotError(f"plan {plan.name}: --from-zoo, --max-experts, --max-students, --experts-only and --transfer are for count "
                          "plans (cpu-quadruped)")
    out = args.out or Path("runs/study")
    summary = run_study(plan, out, plan.resources.override(**cli_resources(args)), log=console.print)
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
    from genbot.zoo import check_root, store

    out = output_dir(args.out or Path("results") / plan.name, "--out")
    work = output_dir(args.work or Path("runs") / plan.name, "--work")
    for file in args.transfer or ():
        if not Path(file).is_file():
            raise GenbotError(f"--transfer {file}: no such robot file (expected a URDF or MJCF)")
    summary = run_campaign(plan, out, check_root(args.zoo), work, from_zoo=args.from_zoo, max_experts=args.max_experts,
                           max_students=args.max_students, experts_only=args.experts_only,
                           resources=plan.resources.override(**cli_resources(args)), log=console.print,
                           transfer_robots=tuple(Path(f) for f in args.transfer or ()))
    if args.experts_only:
        return
    for point in summary["points"]:
        console.print(f"  {point['count']:3d} robots ({point['seeds']} seeds): test return {point['mean_return']:.2f} "
                      f"+- {point['seed_std']:.2f} (zero action {summary['zero_action'] or float('nan'):.2f})")
    console.print(f"verdict: {summary['verdict']}")
    console.print(f"figure {out / 'scaling.png'}, report {out / 'report.md'}, points {out / 'points.csv'}")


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
    from genbot.zoo import check_root, store

    out, console, plan = args.out, rich_console(), load_plan(args.plan)
    if not isinstance(plan, CountPlan):
        raise GenbotError(f"--plan {args.plan}: the main job takes a count plan (pipeline, cpu-quadruped or a JSON file with counts)")
    root = check_root(args.zoo, must_exist=True)
    console.print(f"[bold]GenBot pipeline[/]: a student distilled from up to {PIPELINE_ROBOTS} pretrained experts of {root} -> {out}")
    summary = run_campaign(plan, out / "study", root, out / "work", max_experts=0, resources=plan.resources.override(**cli_resources(args)),
                           log=console.print, student_root=out / "zoo", max_pool=PIPELINE_ROBOTS)
    if not summary["students"]:
        raise GenbotError(f"--zoo {root}: no expert of the plan's draw at or above the gate {plan.gate:g} "
                          "(`genbot study cpu-quadruped --max-experts 1` trains the next one: a first pass is about an hour on 2 cores)")
    student = summary["students"][0]
    entry_folder = out / "zoo" / student["student"]
    policy = urma_from(str(entry_folder / store.URMA_FILE))
    tests = [r["robot"] for r in summary["per_robot"]]
    ids = sorted(set(tests) | set(student["robots"]))
    variants = [parse_id(i) for i in ids]
    figures = analyse(policy.model, [robot_from(i) for i in ids], ids, [v.robot_class for v in variants], [v.knees for v in variants],
                      out / "latents", ("pca", "tsne"))
    onnx_path = entry_folder / store.ONNX_FILE
    robot = robot_from(tests[0])
    sim = SimulatedRobot(robot)
    loop = ControlLoop(sim, OnnxPolicyRunner(onnx_path), robot)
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


def register(sub: argparse._SubParsersAction) -> None:
    """This module's subcommands, on the `genbot` parser's `sub`."""
    p = command(sub, "study", help="run a scaling-study plan end to end (resumable)")
    p.add_argument("plan", help="paper, tiny, cpu-quadruped, or a plan JSON file")
    p.add_argument("--out", type=Path, help="report folder (default: runs/study; count plans: results/PLAN)")
    add_resource_args(p)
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

    p = command(sub, "pipeline", help="the main job: a student from the zoo's experts, held-out evaluation, ONNX, latents, deployment")
    p.add_argument("--out", type=Path, default=Path("runs/pipeline"))
    p.add_argument("--zoo", type=Path, help="zoo with the pretrained experts (default: $GENBOT_ZOO or the repository's zoo/)")
    p.add_argument("--plan", default="pipeline", help="the count plan whose schedule and test robots it uses")
    add_resource_args(p)
    p.set_defaults(func=cmd_pipeline)
