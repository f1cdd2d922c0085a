"""Deployment: zero-shot transfer to a URDF/MJCF robot and the 50 Hz ONNX control loop."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from genbot.cli.args import FINITE, POSITIVE, POSITIVE_FLOAT, add_robot_file_args, command
from genbot.cli.inputs import policy_from, robot_from


def cmd_transfer(args: argparse.Namespace) -> None:
    from genbot.deploy.transfer import GO2_KNEE_PRESET, transfer
    from genbot.generate.importer import parse_assignments

    policy = policy_from(args.policy, "cpu")
    robot = robot_from(args.robot, args)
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


def cmd_deploy_sim(args: argparse.Namespace) -> None:
    import numpy as np

    from genbot.deploy.loop import ControlLoop, SimulatedRobot
    from genbot.policy.export import OnnxPolicyRunner

    robot = robot_from(args.robot, args)
    sim = SimulatedRobot(robot)
    loop = ControlLoop(sim, OnnxPolicyRunner(args.onnx), robot, max_speed=args.max_speed)
    velocity = np.array([args.vx, 0.0, 0.0])
    report = loop.run(args.seconds, lambda t: velocity, realtime=not args.fast)
    print(json.dumps({**report.summary(), "final_trunk_height": sim.trunk_height}))


def register(sub: argparse._SubParsersAction) -> None:
    """This module's subcommands, on the `genbot` parser's `sub`."""
    p = command(sub, "transfer", help="zero-shot evaluation of a policy on a URDF/MJCF robot")
    p.add_argument("policy", help="zoo id, checkpoint, run folder or weights file")
    p.add_argument("--robot", required=True, help="URDF, MJCF or CLASS/INDEX")
    add_robot_file_args(p)
    p.add_argument("--max-speed", type=POSITIVE_FLOAT, help="cap on every velocity command component (paper: Go2 0.8, H1 0.5)")
    p.add_argument("--limit-joint", help="NAME=FRACTION,...: restrict joints to a fraction of their range")
    p.add_argument("--preset", choices=("go2-knees",), help="the paper's 12 Go2 knee configurations")
    p.add_argument("--envs", type=POSITIVE, default=256)
    p.add_argument("--json", type=Path)
    p.set_defaults(func=cmd_transfer)

    p = command(sub, "deploy-sim", help="the 50 Hz ONNX control loop against a simulated robot")
    p.add_argument("onnx", type=Path)
    p.add_argument("robot")
    p.add_argument("--seconds", type=POSITIVE_FLOAT, default=5.0)
    p.add_argument("--vx", type=FINITE, default=0.5)
    p.add_argument("--max-speed", type=POSITIVE_FLOAT)
    p.add_argument("--fast", action="store_true", help="do not wait for real time")
    add_robot_file_args(p)
    p.set_defaults(func=cmd_deploy_sim)
