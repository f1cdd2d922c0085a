"""The simulated scene of one robot: its MjModel prepared for the locomotion MDP, plus index maps.

From a RobotModel (generated or imported) we (1) turn each torque motor into a PD servo
(force = g*ctrl + b1*q + b2*qd, clamped to the joint's max torque), so the PD law runs at the
physics rate inside MuJoCo with per-env gains for randomisation and the joint-limit layer;
(2) add contact sensors (every robot body vs the floor, and the robot vs itself) that report the
number of contacts and the net force, i.e. contact forces per body; (3) declare the floor's
contacts as explicit geom pairs, so MuJoCo skips its broadphase for them (robot-robot contacts of
self-colliding classes keep it): the same contacts with the same parameters, bit-identical
trajectories, and 1.02-1.21x the physics steps/s of quadrupeds and hexapods (benchmarks/env_step.py);
and (4) precompute the constants the MDP uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from genbot.generate.description import joint_ids, set_nominal
from genbot.generate.robot import RobotModel
from genbot.generate.tables import TABLES

# mjtConDataBit found | force, reduced to the net force over all matching contacts.
_FOUND_FORCE, _NETFORCE = 1 | 2, 3


def _contact_sensor(spec: mujoco.MjSpec, name: str, obj: tuple, ref: tuple) -> None:
    spec.add_sensor(
        name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=obj[0], objname=obj[1],
        reftype=ref[0], refname=ref[1], intprm=[_FOUND_FORCE, _NETFORCE, 1],
    )


def _floor_contacts_as_pairs(spec: mujoco.MjSpec) -> None:
    """Replace the world's (floor's) dynamic contacts with one explicit pair per robot geom it can
    touch. Unspecified pair parameters are mixed from the two geoms at compile time exactly as for
    dynamic contacts; pair_friction and pair_solref are then what domain randomisation writes.
    Pairs name their geoms, so unnamed geoms (imported URDFs) get a name first."""
    for i, geom in enumerate(spec.geoms):
        if not geom.name:
            geom.name = f"genbot_geom_{i}"
    world = list(spec.worldbody.geoms)
    robot = [g for g in spec.geoms if g.parent != spec.worldbody]

    def collide(a, b) -> bool:
        return bool(a.contype & b.conaffinity or b.contype & a.conaffinity)

    for floor in world:
        for geom in robot:
            if collide(floor, geom):
                spec.add_pair(geomname1=floor.name, geomname2=geom.name)
    self_colliding = {id(g) for g in robot for h in robot if g is not h and collide(g, h)}
    for geom in world + [g for g in robot if id(g) not in self_colliding]:
        geom.contype, geom.conaffinity = 0, 0


@dataclass
class Scene:
    """A compiled env model and everything the MDP needs to index it, as torch constants."""

    model: mujoco.MjModel
    trunk: int
    feet: torch.Tensor  # body ids [F]
    qpos_adr: torch.Tensor  # [J]
    dof_adr: torch.Tensor  # [J]
    q_cols: slice | torch.Tensor  # qpos_adr as a slice where consecutive (a view, not a gather)
    qd_cols: slice | torch.Tensor  # dof_adr likewise
    contact_bodies: torch.Tensor  # body ids [B] with a floor-contact sensor (every robot body), in order
    contact_sensor_adr: int  # start of B consecutive (found, force x3) blocks
    foot_slots: torch.Tensor  # [F] positions of the feet within contact_bodies
    self_sensor_adr: int
    nominal: torch.Tensor  # [J]
    soft_lower: torch.Tensor
    soft_upper: torch.Tensor
    restricted: torch.Tensor  # bool [J]
    max_velocity: torch.Tensor
    nominal_height: float
    feet_y_target: float
    foot_pairs: list[tuple[int, int]]
    joint_descriptors: torch.Tensor  # d_j [J, 18]
    general_constants: torch.Tensor  # [11]

    @property
    def num_joints(self) -> int:
        return len(self.qpos_adr)


def _columns(adr: torch.Tensor) -> slice | torch.Tensor:
    """`adr` as a slice when its addresses are consecutive, else itself."""
    first = int(adr[0]) if len(adr) else 0
    return slice(first, first + len(adr)) if torch.equal(adr.cpu(), torch.arange(first, first + len(adr))) else adr


def _feet_y_distance(model: mujoco.MjModel, robot: RobotModel, feet: list[int], pairs) -> float:
    """Mean lateral distance of each left/right foot pair in the trunk frame at the nominal pose."""
    data = mujoco.MjData(model)
    set_nominal(model, data, robot.description, robot.measurements.spawn_height)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.description.trunk_body)
    rot = data.xmat[trunk].reshape(3, 3)
    local = (data.xpos[feet] - data.xpos[trunk]) @ rot
    return float(np.mean([abs(local[a, 1] - local[b, 1]) for a, b in pairs])) if pairs else 0.0


def build_scene(robot: RobotModel, device: str | torch.device = "cpu", floor_pairs: bool = True) -> Scene:
    """`floor_pairs=False` keeps the floor in MuJoCo's broadphase (the benchmark's baseline)."""
    desc = robot.description
    spec = robot.spec.copy()
    if floor_pairs:
        _floor_contacts_as_pairs(spec)
    kp, kd = desc.kp, desc.kd
    for actuator, effort in zip(spec.actuators, desc.max_torque):
        actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        actuator.gainprm = [kp] + [0.0] * 9
        actuator.biasprm = [0.0, -kp, -kd] + [0.0] * 7
        actuator.forcerange = [-effort, effort]
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    body = mujoco.mjtObj.mjOBJ_BODY
    robot_bodies = [b.name for b in spec.bodies if b.name != "world"]
    for name in robot_bodies:
        _contact_sensor(spec, f"contact_{name}", (body, name), (body, "world"))
    _contact_sensor(spec, "contact_self", (mujoco.mjtObj.mjOBJ_XBODY, desc.trunk_body), (mujoco.mjtObj.mjOBJ_XBODY, desc.trunk_body))
    model = spec.compile()

    def sensor_adr(name: str) -> int:
        return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])

    ids = joint_ids(model, desc.joint_names)
    feet = [mujoco.mj_name2id(model, body, f) for f in desc.foot_bodies]
    pairs = list(TABLES[desc.robot_class].foot_pairs) if len(feet) == len(TABLES[desc.robot_class].foot_pairs) * 2 else []

    def t(x, dtype=torch.float32):
        return torch.as_tensor(np.asarray(x), dtype=dtype, device=device)

    qpos_adr, dof_adr = t(model.jnt_qposadr[ids], torch.long), t(model.jnt_dofadr[ids], torch.long)
    return Scene(
        model=model,
        trunk=mujoco.mj_name2id(model, body, desc.trunk_body),
        feet=t(feet, torch.long),
        qpos_adr=qpos_adr,
        dof_adr=dof_adr,
        q_cols=_columns(qpos_adr),
        qd_cols=_columns(dof_adr),
        contact_bodies=t([mujoco.mj_name2id(model, body, b) for b in robot_bodies], torch.long),
        contact_sensor_adr=sensor_adr(f"contact_{robot_bodies[0]}"),
        foot_slots=t([robot_bodies.index(f) for f in desc.foot_bodies], torch.long),
        self_sensor_adr=sensor_adr("contact_self"),
        nominal=t(desc.nominal),
        soft_lower=t(desc.soft_lower),
        soft_upper=t(desc.soft_upper),
        restricted=t([n in desc.restricted_joints for n in desc.joint_names], torch.bool),
        max_velocity=t(desc.max_velocity),
        nominal_height=robot.measurements.spawn_height,
        feet_y_target=_feet_y_distance(model, robot, feet, pairs),
        foot_pairs=pairs,
        joint_descriptors=t(robot.joint_descriptors),
        general_constants=t(robot.general_constants),
    )
