"""Zero-shot transfer to robots described only by a URDF/MJCF (paper Sec. 4.2, App. E.2).

`restrict_joints` narrows joints to a fraction of their range about the nominal angle, through
the software joint-limit layer (target projection + Kp 60 / Kd 1 while outside), and updates the
descriptors accordingly, exactly as the generator's knee-limit variants do.
"""

from __future__ import annotations

from dataclasses import replace

from genbot.errors import GenbotError
from genbot.experts.evaluate import Evaluation, evaluate
from genbot.experts.policy import Policy
from genbot.generate.description import scale_limits
from genbot.generate.robot import RobotModel

GO2_KNEES = ("FL_calf_joint", "FR_calf_joint", "RL_calf_joint", "RR_calf_joint")
GO2_KNEE_PRESET: tuple[dict[str, float], ...] = tuple({knee: f} for knee in GO2_KNEES for f in (0.2, 0.4, 0.6))
"""The paper's 12 Go2 knee configurations: each knee alone at 20, 40 or 60 % of its range."""


def restrict_joints(robot: RobotModel, limits: dict[str, float]) -> RobotModel:
    desc = robot.description
    unknown = set(limits) - set(desc.joint_names)
    if unknown:
        raise GenbotError(f"--limit-joint: no joint named {', '.join(sorted(unknown))} (joints: {', '.join(desc.joint_names)})")
    bad = {n: f for n, f in limits.items() if not 0.0 < f <= 1.0}
    if bad:
        raise GenbotError(f"--limit-joint: fractions must be in (0, 1], got {bad}")
    lower, upper = list(desc.soft_lower), list(desc.soft_upper)
    for name, fraction in limits.items():
        k = desc.joint_names.index(name)
        lower[k], upper[k] = scale_limits(desc.lower[k], desc.upper[k], desc.nominal[k], fraction)
    restricted = {**desc.restricted_joints, **limits}
    return RobotModel.from_spec(robot.spec, replace(desc, soft_lower=lower, soft_upper=upper, restricted_joints=restricted))


def transfer(policy: Policy, robot: RobotModel, name: str, max_speed: float | None = None,
             limits: dict[str, float] | None = None, num_envs: int = 256, seed: int = 1) -> Evaluation:
    if limits:
        robot = restrict_joints(robot, limits)
    return evaluate(policy, robot, name, num_envs=num_envs, seed=seed, max_speed=max_speed)
