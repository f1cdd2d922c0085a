"""The command line's argument types and the option groups several commands share. Torch-free, like
every module the parser imports, so `genbot --help` is instant."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from typing import Any, Callable

from genbot.generate.tables import CLASSES
from genbot.resources import BACKENDS, EXECUTORS, StageResources


def _int_type(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer >= `low` (0 means 0, never "the default"), <= `high` where given."""
    expected = f"an integer in [{low}, {high}]" if high is not None else "a positive integer" if low == 1 else f"an integer >= {low}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}") from None
        if value < low or (high is not None and value > high):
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

POSITIVE, COUNT, PORT = _int_type(1), _int_type(0), _int_type(0, 65535)
POSITIVE_FLOAT, NONNEGATIVE_FLOAT, FINITE = _float_type(0.0, low_open=True), _float_type(0.0), _float_type()
UNIT_INTERVAL = _float_type(0.0, 1.0)


def THREADS(text: str) -> int | str:
    """An argparse type: `auto` or a positive number of threads."""
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected auto or a positive integer")
    return value



class Parser(argparse.ArgumentParser):
    """argparse's own errors as the one line every GenBot error is (no usage block), exit 2."""

    def error(self, message: str):
        sys.stderr.write(f"genbot: error: {message} (see `{self.prog} --help`)\n")
        sys.exit(2)


class DefaultsHelp(argparse.HelpFormatter):
    """Subcommand help that shows each option's default, unless the help text already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.option_strings and action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text



def command(sub: argparse._SubParsersAction, name: str, **kwargs: Any) -> argparse.ArgumentParser:
    """A subcommand's parser, its help showing each option's default."""
    return sub.add_parser(name, formatter_class=DefaultsHelp, **kwargs)

def add_robot_file_args(p: argparse.ArgumentParser) -> None:
    """Import options for a robot given as a URDF/MJCF file (ignored for GenBot ids)."""
    g = p.add_argument_group("robot file import")
    g.add_argument("--feet", help="comma-separated foot link names (default: lowest leaf links)")
    g.add_argument("--nominal", help="NAME=ANGLE,... (default: the class's nominal rules)")
    g.add_argument("--class", dest="robot_class", choices=CLASSES, help="the robot's class (default: from its foot count)")
    g.add_argument("--max-velocity", type=POSITIVE_FLOAT, help="joint velocity limit for MJCF files that carry none (rad/s)")
    g.add_argument("--max-torque", type=POSITIVE_FLOAT, help="torque limit for MJCF joints with no actuator or force range (N m)")


def add_resource_args(p: argparse.ArgumentParser, backend: bool = True, envs_default: int | None = None) -> None:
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


def cli_resources(args: argparse.Namespace) -> dict[str, Any]:
    """The resource options the user gave (None where not), as StageResources fields."""
    return {"backend": getattr(args, "backend", None), "device": args.device, "executor": args.executor, "address": args.address,
            "workers": args.workers, "gpus": args.gpus_per_task, "retries": args.retries}


def stage_resources(args: argparse.Namespace) -> StageResources:
    return replace(StageResources(), **{k: v for k, v in cli_resources(args).items() if v is not None})


def add_sim_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKENDS, help="physics backend (default: the preset's)")
    p.add_argument("--device", help="torch/warp device, e.g. cuda:0 (default: cuda:0 for warp, else cpu)")
    p.add_argument("--envs", type=POSITIVE, help="parallel envs (default: the preset's)")
