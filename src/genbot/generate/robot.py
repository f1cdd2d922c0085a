"""Assemble one GenBot-1K robot: variant -> tree -> description -> MJCF/URDF -> descriptors.

Also the physical plausibility check every generated robot goes through: hold the nominal pose
under the class PD gains and see whether it stays finite and upright.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from genbot.errors import GenbotError
from genbot.generate import mjcf
from genbot.generate.description import (
    Measurements,
    RobotDescription,
    general_constants,
    joint_descriptors,
    joint_ids,
    measure,
    nominal_pose,
    scale_limits,
    set_nominal,
)
from genbot.generate.morphology import build_tree
from genbot.generate.tables import TABLES
from genbot.generate.tree import Tree
from genbot.generate.urdf import tree_to_urdf
from genbot.generate.variants import Variant

SCHEMA_VERSION = 1


@dataclass
class RobotModel:
    """A robot ready to simulate: compiled model, description and URMA descriptors."""

    description: RobotDescription
    model: mujoco.MjModel
    spec: mujoco.MjSpec
    measurements: Measurements
    joint_descriptors: np.ndarray  # d_j [J, 18]
    general_constants: np.ndarray  # constant part of o_g [11]

    @classmethod
    def from_spec(cls, spec: mujoco.MjSpec, description: RobotDescription) -> "RobotModel":
        model = spec.compile()
        m = measure(model, description)
        return cls(description, model, spec, m, joint_descriptors(description, m), general_constants(description, m))

    def descriptor_dict(self) -> dict[str, Any]:
        m = self.measurements
        return {
            "spawn_height": m.spawn_height,
            "bbox_min": m.bbox_min.tolist(),
            "bbox_max": m.bbox_max.tolist(),
            "dimensions": m.dimensions.tolist(),
            "total_mass": m.mass,
            "foot_size": m.foot_size.tolist(),
            "joint_descriptors": self.joint_descriptors.tolist(),
            "general_constants": self.general_constants.tolist(),
        }


def restrict_joints(robot: RobotModel, limits: dict[str, float]) -> RobotModel:
    """`robot` with each named joint narrowed to a fraction of its range about the nominal angle,
    through the software joint-limit layer (target projection + Kp 60 / Kd 1 while outside), its
    descriptors updated: exactly what the generator's knee-limit variants do to its own robots,
    applied to any robot (a transfer URDF, the OOD curve's test robots)."""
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


@dataclass
class GeneratedRobot(RobotModel):
    variant: Variant | None = None
    tree: Tree | None = None
    excluded_pairs: int = 0

    def urdf(self) -> str:
        return tree_to_urdf(self.tree, self.description.name)

    def metadata(self) -> dict[str, Any]:
        v = self.variant
        return {
            "schema_version": SCHEMA_VERSION,
            "id": v.id,
            "class": v.robot_class,
            "index": v.index,
            "knees_per_leg": v.knees,
            "geometry_variant": {"index": v.geometry_index, "kind": v.geometry.kind, "factor": v.geometry.factor, "name": v.geometry.name},
            "joint_limit_variant": {"index": v.joint_limit_index, "legs": list(v.joint_limit.legs), "factor": v.joint_limit.factor, "name": v.joint_limit.name},
            **self.description.to_dict(),
            "num_joints": self.description.num_joints,
            "excluded_self_contact_pairs": self.excluded_pairs,
            **self.descriptor_dict(),
        }


def describe_variant(variant: Variant, tree: Tree) -> RobotDescription:
    table = TABLES[variant.robot_class]
    joints = tree.actuated_joints
    names = [j.name for j in joints]
    nominal = nominal_pose(names, table.nominal if variant.knees else table.nominal_no_knee)
    jl = variant.joint_limit
    restricted = {f"{leg}_knee_joint": jl.factor for leg in jl.legs}
    soft = [
        scale_limits(j.props.lower, j.props.upper, q, restricted.get(j.name, 1.0)) for j, q in zip(joints, nominal)
    ]
    feet = [link.name for link in tree.links if re.fullmatch(table.feet_regex, link.name)]
    return RobotDescription(
        name=variant.robot_id.slug,
        robot_class=variant.robot_class,
        joint_names=names,
        nominal=nominal,
        lower=[j.props.lower for j in joints],
        upper=[j.props.upper for j in joints],
        soft_lower=[lo for lo, _ in soft],
        soft_upper=[hi for _, hi in soft],
        max_torque=[j.props.effort for j in joints],
        max_velocity=[j.props.velocity for j in joints],
        kp=table.kp,
        kd=table.kd,
        action_scale=table.action_scale,
        trunk_body=table.trunk,
        foot_bodies=feet,
        restricted_joints=restricted,
    )


def build_robot(variant: Variant) -> GeneratedRobot:
    table = TABLES[variant.robot_class]
    tree = build_tree(variant)
    desc = describe_variant(variant, tree)
    spec = mjcf.build_spec(tree, desc, table.armature, table.self_collision, 0.0)
    model = spec.compile()
    spawn = measure(model, desc).spawn_height
    spec.body(tree.root.name).pos = [0.0, 0.0, spawn]
    key = spec.key("nominal")
    key.qpos = [0.0, 0.0, spawn, *list(key.qpos)[3:]]
    excluded = 0
    if table.self_collision:
        data = mujoco.MjData(model)
        set_nominal(model, data, desc, spawn + 1.0)
        excluded = mjcf.exclude_initial_self_contacts(spec, model, data)
    robot = GeneratedRobot.from_spec(spec, desc)
    robot.variant, robot.tree, robot.excluded_pairs = variant, tree, excluded
    return robot


@dataclass(frozen=True)
class HoldResult:
    finite: bool
    final_height: float
    spawn_height: float

    @property
    def sagged(self) -> bool:
        """Trunk ended below half its spawn height: the robot cannot carry itself at nominal."""
        return not self.finite or self.final_height < 0.5 * self.spawn_height


def hold_nominal(robot: RobotModel, seconds: float = 1.0) -> HoldResult:
    """Hold the nominal pose with the class PD law (at the physics rate, torques clipped)."""
    model, desc = robot.model, robot.description
    data = mujoco.MjData(model)
    spawn = robot.measurements.spawn_height
    set_nominal(model, data, desc, spawn)
    ids = joint_ids(model, desc.joint_names)
    qadr, vadr = model.jnt_qposadr[ids], model.jnt_dofadr[ids]
    q_nom, effort = np.asarray(desc.nominal), np.asarray(desc.max_torque)
    for _ in range(int(round(seconds / model.opt.timestep))):
        tau = desc.kp * (q_nom - data.qpos[qadr]) - desc.kd * data.qvel[vadr]
        data.ctrl[:] = np.clip(tau, -effort, effort)
        mujoco.mj_step(model, data)
    finite = bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())
    return HoldResult(finite, float(data.qpos[2]) if finite else float("nan"), spawn)
