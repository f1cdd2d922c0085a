"""The robots: generate GenBot-1K, its statistics, one robot's descriptors, a split's ids, a gallery
of thumbnails and the browser viewer."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from genbot.cli.args import COUNT, PORT, POSITIVE, POSITIVE_FLOAT, UNIT_INTERVAL, add_robot_file_args, command
from genbot.cli.console import progress_bar, rich_console
from genbot.cli.inputs import policy_from, robot_from


def cmd_generate(args: argparse.Namespace) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from rich.table import Table

    from genbot.generate.dataset import generate, select_variants

    variants = select_variants(args.classes.split(",") if args.classes else None, args.ids.split(",") if args.ids else None)
    console = rich_console()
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
    console = rich_console()
    console.print(table)
    console.print(f"figure: {png}")


def cmd_describe(args: argparse.Namespace) -> None:
    from genbot.spec import GENERAL_CONSTANT_FIELDS, JOINT_DESCRIPTOR_FIELDS

    robot = robot_from(args.robot, args)
    d = robot.description
    if args.json:
        print(json.dumps({**d.to_dict(), **robot.descriptor_dict()}, indent=1))
        return
    from rich.table import Table

    console = rich_console()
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


def cmd_gallery(args: argparse.Namespace) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from genbot.analysis.gallery import gallery
    from genbot.generate.splits import select

    ids = [r.id for r in select(args.robots)]
    console = rich_console()
    with progress_bar(console, "gallery") as progress:
        task = progress.add_task("robots", total=len(ids), status="")
        result = gallery(ids, args.out, jobs=args.jobs, on_done=lambda row: progress.advance(task))
    console.print(f"{result['robots']} robots: {args.out / 'index.html'}; sheets {', '.join(str(args.out / s) for s in result['sheets'].values())}")


def cmd_view(args: argparse.Namespace) -> None:
    from genbot.analysis.viewer import PolicyViewer

    policy = policy_from(args.policy, "cpu") if args.policy else None
    viewer = PolicyViewer(robot_from(args.robot, args), args.robot, policy, host=args.host, port=args.port, curriculum=args.curriculum)
    print(f"genbot view: {args.robot} at {viewer.url} (Ctrl-C to stop)", flush=True)
    viewer.run(args.seconds)


def register(sub: argparse._SubParsersAction) -> None:
    """This module's subcommands, on the `genbot` parser's `sub`."""
    p = command(sub, "generate", help="build GenBot-1K (MJCF + URDF + metadata) into a folder")
    p.add_argument("out", type=Path)
    p.add_argument("--jobs", type=POSITIVE, default=None, help="worker processes (default: all cores)")
    p.add_argument("--classes", help="comma-separated subset of humanoid,quadruped,hexapod")
    p.add_argument("--ids", help="comma-separated robot ids instead of whole classes")
    p.add_argument("--quiet", action="store_true", help="no progress bar when not on a terminal")
    p.set_defaults(func=cmd_generate)

    p = command(sub, "stats", help="dataset statistics figure (paper Fig. 3) and summary table")
    p.add_argument("out", type=Path)
    p.add_argument("--png", type=Path, help="figure path (default OUT/stats.png)")
    p.set_defaults(func=cmd_stats)

    p = command(sub, "describe", help="descriptors of a GenBot id, URDF or MJCF")
    p.add_argument("robot", help="CLASS/INDEX, path/to/robot.urdf or path/to/robot.xml")
    add_robot_file_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_describe)

    p = command(sub, "split", help="print the robots of a selection, e.g. quadruped:train@0.2 or all:test")
    p.add_argument("spec")
    p.add_argument("--seed", type=COUNT, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_split)

    p = command(sub, "gallery", help="thumbnails of many robots: a contact sheet per class and an index.html grid")
    p.add_argument("out", type=Path)
    p.add_argument("--robots", default="all", help="selection (default: all 1,012 robots)")
    p.add_argument("--jobs", type=POSITIVE, help="render processes (default: all cores)")
    p.set_defaults(func=cmd_gallery)

    p = command(sub, "view", help="a browser viewer: the robot at its nominal pose, or driven by a policy with command sliders")
    p.add_argument("robot", help="CLASS/INDEX, URDF or MJCF")
    p.add_argument("--policy", help="zoo id, checkpoint, run folder or weights file (default: hold the nominal pose)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0 to reach it from other machines)")
    p.add_argument("--port", type=PORT, default=8080, help="port (0: any free one)")
    p.add_argument("--curriculum", type=UNIT_INTERVAL, default=0.0, help="randomisation level (0: none, no pushes)")
    p.add_argument("--seconds", type=POSITIVE_FLOAT, help="stop after this long (default: run until Ctrl-C)")
    add_robot_file_args(p)
    p.set_defaults(func=cmd_view)
