"""The `genbot` command. Heavy libraries are imported inside each subcommand so `--help` is instant."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable

from genbot.errors import GenbotError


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
    table = Table(title=f"GenBot-1K in {args.out}")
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
    from genbot.generate.description import GENERAL_CONSTANT_FIELDS, JOINT_DESCRIPTOR_FIELDS
    from genbot.generate.importer import import_robot, parse_assignments

    robot = import_robot(
        args.robot,
        feet=args.feet.split(",") if args.feet else None,
        nominal=parse_assignments(args.nominal, "--nominal"),
        robot_class=args.robot_class,
        max_velocity=args.max_velocity,
    )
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="genbot", description="GenBot: cross-embodiment robot learning")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("generate", help="build GenBot-1K (MJCF + URDF + metadata) into a folder")
    p.add_argument("out", type=Path)
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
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
    p.add_argument("--feet", help="comma-separated foot link names (default: lowest leaf links)")
    p.add_argument("--nominal", help="NAME=ANGLE,... (default: the class's nominal rules)")
    p.add_argument("--class", dest="robot_class", help="humanoid, quadruped or hexapod (default: from foot count)")
    p.add_argument("--max-velocity", type=float, help="joint velocity limit for MJCF files that carry none (rad/s)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_describe)

    p = sub.add_parser("split", help="print the robots of a selection, e.g. quadruped:train@0.2 or all:test")
    p.add_argument("spec")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_split)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], None] = args.func
    try:
        func(args)
    except GenbotError as e:
        print(f"genbot: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("genbot: interrupted; finished work is kept and a rerun resumes", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
