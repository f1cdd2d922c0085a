"""What a policy needs to know about a robot, and the URMA descriptors computed from it.

`RobotDescription` is the same for a generated robot and for one imported from a URDF/MJCF:
joints in policy order with limits, gains and nominal pose, the trunk and feet. `measure`
computes the physical quantities (spawn height, bounding box, mass, foot size, joint frames)
from a compiled MjModel, and `joint_descriptors` / `general_constants` turn them into the
paper's d_j (18 per joint) and the constant part of o_g (11 of its 20), with the released
code's normalisations (released-code note 2.2, 2.4) and without its bugs (per-joint gains, not joint 0's).
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from genbot.errors import GenbotError
from genbot.generate.geometry import aabb, collision_geoms

ANGLE_SCALE = 4.6
TORQUE_SCALE, TORQUE_SHIFT = 500.0, 1.0
VELOCITY_SCALE, VELOCITY_SHIFT = 17.5, 1.0
GAIN_SCALES = np.array([50.0, 1.0, 0.4])  # Kp, Kd, sigma; each then minus 1
MASS_SCALE = 85.0
DIMENSION_SCALE = 1.0
JOINT_COUNT_SCALE = 15.0
FOOT_SIZE_SCALE = 0.25


@dataclass
class RobotDescription:
    """A robot as the environment and the policy see it; serialised into `robot.json`."""

    name: str
    robot_class: str
    joint_names: list[str]
    nominal: list[float]
    lower: list[float]
    upper: list[float]
    soft_lower: list[float]
    """Joint range after the software knee-limit scale (equal to the hard range when unrestricted)."""
    soft_upper: list[float]
    max_torque: list[float]
    max_velocity: list[float]
    kp: float
    kd: float
    action_scale: float
    trunk_body: str
    foot_bodies: list[str]
    restricted_joints: dict[str, float] = field(default_factory=dict)
    """Joint name -> knee-limit scale for the joints under the software limit layer."""

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def scale_limits(lower: float, upper: float, nominal: float, factor: float) -> tuple[float, float]:
    """Scale a joint range about the nominal angle, the fixed point (App. B.2, released-code note 1.7)."""
    return factor * lower + (1 - factor) * nominal, factor * upper + (1 - factor) * nominal


def nominal_pose(joint_names: list[str], rules: tuple[tuple[str, float], ...]) -> list[float]:
    """Nominal angles from ordered (regex, angle) rules; every joint must match one rule."""
    out, missing = [], []
    for name in joint_names:
        angle = next((a for pattern, a in rules if re.search(pattern, name, re.IGNORECASE)), None)
        if angle is None:
            missing.append(name)
        out.append(0.0 if angle is None else angle)
    if missing:
        raise GenbotError(f"no nominal angle for joint(s) {', '.join(missing)}: pass --nominal NAME=ANGLE,...")
    return out


@dataclass
class Measurements:
    """Physical quantities of a robot at its nominal pose, feet on the floor (z_min = 0)."""

    spawn_height: float
    bbox_min: np.ndarray
    bbox_max: np.ndarray
    mass: float
    foot_size: np.ndarray
    joint_positions: np.ndarray  # [J, 3], same frame as the box
    joint_axes: np.ndarray  # [J, 3], world frame

    @property
    def dimensions(self) -> np.ndarray:
        return self.bbox_max - self.bbox_min


def joint_ids(model: mujoco.MjModel, names: list[str]) -> np.ndarray:
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names])


def set_pose(model: mujoco.MjModel, data: mujoco.MjData, joint_names: list[str], angles: list[float], height: float) -> None:
    """Root at (0, 0, height) upright, the named joints at `angles`, velocities zero."""
    mujoco.mj_resetData(model, data)
    data.qpos[:3] = (0.0, 0.0, height)
    data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    data.qpos[model.jnt_qposadr[joint_ids(model, joint_names)]] = angles
    mujoco.mj_kinematics(model, data)


def set_nominal(model: mujoco.MjModel, data: mujoco.MjData, desc: RobotDescription, height: float) -> None:
    set_pose(model, data, desc.joint_names, desc.nominal, height)


def measure(model: mujoco.MjModel, desc: RobotDescription) -> Measurements:
    data = mujoco.MjData(model)
    set_nominal(model, data, desc, 0.0)
    lo, hi = aabb(model, data, collision_geoms(model))
    spawn = float(-lo[2])
    shift = np.array([0.0, 0.0, spawn])
    ids = joint_ids(model, desc.joint_names)
    foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, desc.foot_bodies[0])
    foot_geoms = collision_geoms(model, np.array([foot]))
    if len(foot_geoms) == 0:
        raise GenbotError(f"foot body {desc.foot_bodies[0]!r} has no collision geometry")
    foot_lo, foot_hi = aabb(model, data, foot_geoms, frame_body=foot)
    return Measurements(
        spawn_height=spawn,
        bbox_min=lo + shift,
        bbox_max=hi + shift,
        mass=float(model.body_mass.sum()),
        foot_size=np.abs(foot_hi - foot_lo),
        joint_positions=data.xanchor[ids] + shift,
        joint_axes=data.xaxis[ids].copy(),
    )


def _gains(desc: RobotDescription) -> np.ndarray:
    return np.array([desc.kp, desc.kd, desc.action_scale]) / GAIN_SCALES - 1.0


def joint_descriptors(desc: RobotDescription, m: Measurements) -> np.ndarray:
    """d_j, [J, 18] float32, in the order of JOINT_DESCRIPTOR_FIELDS."""
    dims = m.dimensions
    rel = 2.0 * (m.joint_positions - m.bbox_min) / np.where(dims > 0, dims, 1.0) - 1.0
    per_joint = np.column_stack(
        [
            rel,
            m.joint_axes,
            np.asarray(desc.nominal) / ANGLE_SCALE,
            np.asarray(desc.max_torque) / TORQUE_SCALE - TORQUE_SHIFT,
            np.asarray(desc.max_velocity) / VELOCITY_SCALE - VELOCITY_SHIFT,
            np.asarray(desc.soft_lower) / ANGLE_SCALE,
            np.asarray(desc.soft_upper) / ANGLE_SCALE,
        ]
    )
    shared = np.concatenate([_gains(desc), [m.mass / MASS_SCALE - 1.0], dims / DIMENSION_SCALE - 1.0])
    return np.hstack([per_joint, np.tile(shared, (desc.num_joints, 1))]).astype(np.float32)


def general_constants(desc: RobotDescription, m: Measurements) -> np.ndarray:
    """The robot-constant 11 numbers of o_g, in the order of GENERAL_CONSTANT_FIELDS."""
    return np.concatenate(
        [
            _gains(desc),
            [m.mass / MASS_SCALE - 1.0],
            m.dimensions / DIMENSION_SCALE - 1.0,
            [desc.num_joints / JOINT_COUNT_SCALE - 1.0],
            m.foot_size / FOOT_SIZE_SCALE - 1.0,
        ]
    ).astype(np.float32)
