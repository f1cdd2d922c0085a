"""The robots, policies and config overrides a command line names, resolved to objects (heavy
imports inside each, so the parser stays light)."""

from __future__ import annotations

import argparse
from pathlib import Path

from genbot.config import apply_sets


def slug(source: str) -> str:
    """`quadruped/8` -> `quadruped_0008`; a file path -> its stem."""
    from genbot.generate.variants import RobotId, is_id

    return RobotId.parse(source).slug if is_id(source) else Path(source).stem


def robot_from(source: str, args: argparse.Namespace | None = None):
    """A robot from an id or file, with the import options (`args.add_robot_file_args`) where given."""
    from genbot.generate.importer import import_robot, parse_assignments

    if args is None or not hasattr(args, "feet"):
        return import_robot(source)
    return import_robot(source, feet=args.feet.split(",") if args.feet else None, nominal=parse_assignments(args.nominal, "--nominal"),
                        robot_class=args.robot_class, max_velocity=args.max_velocity, max_torque=args.max_torque)


def policy_from(spec: str, device: str):
    """A policy from a zoo id (`zoo:expert/quadruped/0011`), a checkpoint, run folder or weights file."""
    from genbot.zoo import load_policy

    return load_policy(spec, device)


def policy_env(policy, assignments: list[str] | None):
    """The env config a command runs a policy in: the policy's own run config (experts record it),
    else the paper's MDP, with `--set env.FIELD=JSON` on top."""
    from genbot.experts.run_config import policy_env_config

    return apply_sets({"env": policy_env_config(policy)}, assignments)["env"]


def urma_from(spec: str):
    from genbot.policy.student import URMAPolicy
    from genbot.zoo import resolve

    return URMAPolicy(resolve(spec))
