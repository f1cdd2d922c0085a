"""The `genbot` command: one module per layer's commands (`robots`, `experts`, `students`, `study`,
`deploy`, `zoo`), each registering its subcommands beside the functions that run them. Heavy
libraries are imported inside each command, so `--help` is instant."""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering (play, gallery, a study's clips) on headless machines
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from genbot.cli import deploy, experts, robots, students, study, zoo
from genbot.cli.args import Parser, stage_resources
from genbot.errors import GenbotError

COMMAND_GROUPS = (robots, experts, students, study, deploy, zoo)
"""The command modules in the order `genbot --help` lists them: the layers, data flowing down."""


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="genbot", description="GenBot: cross-embodiment robot learning")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in COMMAND_GROUPS:
        group.register(sub)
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
        stage_resources(args).check(steps_envs=args.command != "distill")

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

    row = run_tasks(run_remote, [RemoteCommand(os.getcwd(), tuple(argv))], stage_resources(args), lambda c: {})[0]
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

