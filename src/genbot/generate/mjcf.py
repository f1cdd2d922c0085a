"""Tree -> MjSpec -> MJCF, and the shared physics settings of every GenBot scene.

The MJCF is self-contained: floor, free-floating base, collision primitives, explicit inertias,
one torque (`motor`) actuator per joint (the environment computes the PD law, so gains can be
randomised per env), a `nominal` keyframe at the spawn height, and what MJCF has no field for
(velocity limits, software knee limits, class) as custom data, so `genbot describe robot.xml`
gives the same descriptors as the robot's JSON.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from genbot.generate.tree import Shape, Tree, rpy_to_quat, shape_inertia

if TYPE_CHECKING:
    from genbot.generate.description import RobotDescription

TIMESTEP = 0.005
FLOOR_FRICTION = (1.0, 0.005, 0.0001)
# Pyramidal cones, impratio 10, Newton 10/20: the measured reasons are in docs/decisions/pyramidal-cones.md.
SIM_OPTIONS = {
    "timestep": TIMESTEP,
    "integrator": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "cone": mujoco.mjtCone.mjCONE_PYRAMIDAL,
    "impratio": 10.0,
    "solver": mujoco.mjtSolver.mjSOL_NEWTON,
    "iterations": 10,
    "ls_iterations": 20,
}

# Collision groups: the floor collides with every robot geom; robot geoms collide with each
# other only for classes with self-collision (humanoids, as in the released configs).
FLOOR_BITS = (1, 2)  # contype, conaffinity
ROBOT_BITS = {False: (2, 1), True: (3, 3)}

VELOCITY_NUMERIC = "genbot_max_velocity"
SOFT_LOWER_NUMERIC = "genbot_soft_lower"
SOFT_UPPER_NUMERIC = "genbot_soft_upper"
CLASS_TEXT = "genbot_class"

_GEOM = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
}


def mujoco_size(shape: Shape) -> list[float]:
    """URDF full sizes -> MuJoCo half sizes."""
    if shape.kind == "box":
        return [s / 2 for s in shape.size]
    if shape.kind == "sphere":
        return [shape.size[0], 0.0, 0.0]
    length, radius = shape.size
    return [radius, length / 2, 0.0]


def apply_sim_options(spec: mujoco.MjSpec) -> None:
    for key, value in SIM_OPTIONS.items():
        setattr(spec.option, key, value)


def add_floor(spec: mujoco.MjSpec) -> None:
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
        contype=FLOOR_BITS[0], conaffinity=FLOOR_BITS[1], friction=list(FLOOR_FRICTION),
    )
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)


def build_spec(tree: Tree, desc: "RobotDescription", armature: float, self_collision: bool, spawn_height: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = desc.name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    apply_sim_options(spec)
    add_floor(spec)
    contype, conaffinity = ROBOT_BITS[self_collision]

    bodies = {}
    root = spec.worldbody.add_body(name=tree.root.name, pos=[0, 0, spawn_height])
    root.add_freejoint(name="root")
    bodies[tree.root.name] = root
    parent_joint = {j.child: j for j in tree.joints}
    for link in tree.links:
        if link is not tree.root:
            joint = parent_joint[link.name]
            body = bodies[joint.parent].add_body(name=link.name, pos=list(joint.xyz), quat=list(rpy_to_quat(joint.rpy)))
            bodies[link.name] = body
            if joint.actuated:
                body.add_joint(
                    name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(joint.axis),
                    range=[joint.props.lower, joint.props.upper], limited=True, armature=armature,
                    actfrcrange=[-joint.props.effort, joint.props.effort], actfrclimited=True,
                )
        body = bodies[link.name]
        for i, shape in enumerate(link.shapes):
            body.add_geom(
                name=f"{link.name}_{i}" if i else link.name, type=_GEOM[shape.kind], size=mujoco_size(shape),
                pos=list(shape.xyz), quat=list(rpy_to_quat(shape.rpy)), contype=contype, conaffinity=conaffinity,
            )
        if link.mass > 0:
            main = link.shapes[0]
            body.mass = link.mass
            body.ipos = list(main.xyz)
            body.iquat = list(rpy_to_quat(main.rpy))
            body.inertia = list(shape_inertia(main, link.mass))
        body.explicitinertial = True

    assert [j.name for j in tree.actuated_joints] == desc.joint_names
    add_motors(spec, desc)
    spec.add_numeric(name=VELOCITY_NUMERIC, data=desc.max_velocity)
    spec.add_numeric(name=SOFT_LOWER_NUMERIC, data=desc.soft_lower)
    spec.add_numeric(name=SOFT_UPPER_NUMERIC, data=desc.soft_upper)
    spec.add_text(name=CLASS_TEXT, data=desc.robot_class)
    qpos = np.concatenate([[0.0, 0.0, spawn_height, 1.0, 0.0, 0.0, 0.0], desc.nominal])
    spec.add_key(name="nominal", qpos=list(qpos))
    return spec


def add_motors(spec: mujoco.MjSpec, desc: "RobotDescription") -> None:
    """One torque actuator per policy joint, in policy order, limited to the joint's max torque."""
    for name, effort in zip(desc.joint_names, desc.max_torque):
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-effort, effort], ctrllimited=True
        )


def exclude_initial_self_contacts(spec: mujoco.MjSpec, model: mujoco.MjModel, data: mujoco.MjData) -> int:
    """Exclude body pairs that touch at the nominal pose, so standing still is not a self-collision.

    PhysX filters such template overlaps (e.g. a humanoid's hip links against the pelvis);
    MuJoCo only filters parent-child pairs. `data` must hold the nominal pose. Returns the count.
    """
    mujoco.mj_collision(model, data)
    pairs = set()
    for c in data.contact[: data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if b1 and b2:
            pairs.add((min(b1, b2), max(b1, b2)))
    for b1, b2 in sorted(pairs):
        spec.add_exclude(bodyname1=model.body(b1).name, bodyname2=model.body(b2).name)
    return len(pairs)
