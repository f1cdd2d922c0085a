"""The model zoo's commands: list, show and verify its entries, and add experts, unfinished runs and
students to it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from genbot.cli.args import command
from genbot.cli.console import rich_console
from genbot.errors import GenbotError
from genbot.zoo.store import default_root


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
    rich_console().print(table)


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


def register(sub: argparse._SubParsersAction) -> None:
    """This module's subcommands, on the `genbot` parser's `sub`."""
    p = command(sub, "zoo", help="the model zoo: pretrained experts and students kept in the repository")
    zoo = p.add_subparsers(dest="zoo_command", required=True)

    def zoo_parser(name: str, help: str) -> argparse.ArgumentParser:
        q = command(zoo, name, help=help)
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
