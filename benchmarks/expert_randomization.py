"""Benchmark: what each group of the paper's domain randomisation costs a trained expert.

Evaluates one expert under the paper's protocol (curriculum 1, full randomisation) and again with
one group of Table 1 at a time held at its curriculum-0 value (ranges collapsed to their
midpoint, noise and event probabilities at 0), then with every group held. The ratio column is
each return against the full protocol's, measured in the same run on the same env seed.
Run: .venv/bin/python benchmarks/expert_randomization.py runs/bench_expert [--robot quadruped/8] [--envs 192]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import genbot  # noqa: F401  (sets OMP_WAIT_POLICY=PASSIVE, as the CLI runs: before torch loads OpenMP)
import torch

from genbot.envs.config import RandomizationConfig
from genbot.experts.evaluate import evaluate
from genbot.experts.policy import ExpertPolicy
from genbot.generate.importer import import_robot

GROUPS: dict[str, tuple[str, ...]] = {
    "gains and motor strength": ("motor_strength", "p_gain_factor", "d_gain_factor", "joint_offset"),
    "observation noise and dropout": ("joint_position_noise", "joint_velocity_noise", "angular_velocity_noise", "gravity_noise", "joint_dropout_chance"),
    "pushes": ("push_probability",),
    "action delay": ("action_delay_chance",),
    "contact friction and restitution": ("static_friction", "restitution"),
    "mass, gravity, joint friction and armature": ("added_mass", "gravity_z", "joint_friction", "joint_armature"),
    "start state": ("start_orientation", "start_joint_position", "start_joint_velocity", "start_linear_velocity", "start_angular_velocity"),
}


def held(cfg: RandomizationConfig, names: tuple[str, ...]) -> RandomizationConfig:
    """`cfg` with the named fields at their curriculum-0 value."""
    values = {}
    for name in names:
        value = getattr(cfg, name)
        values[name] = ((value[0] + value[1]) / 2,) * 2 if isinstance(value, tuple) else 0.0
    return dataclasses.replace(cfg, **values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("expert", type=Path, help="an expert run folder or checkpoint")
    parser.add_argument("--robot", default="quadruped/8")
    parser.add_argument("--envs", type=int, default=192)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(2)
    policy, robot, full = ExpertPolicy(args.expert), import_robot(args.robot), RandomizationConfig()
    every = tuple(name for names in GROUPS.values() for name in names)
    print(f"{'held at curriculum 0':44s} {'return':>7s} {'ratio':>6s} {'fell':>5s} {'xy err':>7s}")
    base = None
    for label, names in [("nothing (the paper's protocol)", ())] + list(GROUPS.items()) + [("everything", every)]:
        r = evaluate(policy, robot, args.robot, num_envs=args.envs, seed=args.seed, randomization=held(full, names))
        base = base if base is not None else r.mean_return
        print(f"{label:44s} {r.mean_return:7.2f} {r.mean_return / base:5.2f}x {r.fall_fraction:5.0%} {r.xy_tracking_error:7.3f}", flush=True)


if __name__ == "__main__":
    main()
