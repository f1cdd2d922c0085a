"""Zero-shot transfer to robots described only by a URDF/MJCF (paper Sec. 4.2, App. E.2), with
joints narrowed by `generate.robot.restrict_joints` where asked (the paper's Go2 knee presets)."""

from __future__ import annotations

from genbot.experts.evaluate import Evaluation, evaluate
from genbot.experts.policy import Policy
from genbot.experts.protocol import EvalProtocol
from genbot.generate.robot import RobotModel, restrict_joints

GO2_KNEES = ("FL_calf_joint", "FR_calf_joint", "RL_calf_joint", "RR_calf_joint")
GO2_KNEE_PRESET: tuple[dict[str, float], ...] = tuple({knee: f} for knee in GO2_KNEES for f in (0.2, 0.4, 0.6))
"""The paper's 12 Go2 knee configurations: each knee alone at 20, 40 or 60 % of its range."""


def transfer(policy: Policy, robot: RobotModel, name: str, max_speed: float | None = None,
             limits: dict[str, float] | None = None, num_envs: int = EvalProtocol.num_envs,
             seed: int = EvalProtocol.seed) -> Evaluation:
    if limits:
        robot = restrict_joints(robot, limits)
    return evaluate(policy, robot, name, num_envs=num_envs, seed=seed, max_speed=max_speed)
