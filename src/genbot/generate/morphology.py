"""Construction rules of App. B.2: turn a Variant into a kinematic Tree.

One function per class places links and joints; every size, mass and limit comes from
`tables.py` after the variant's geometry scaling. The layouts follow the released generator
(released-code note 1.3-1.5) so that robots and their indices mean what they mean in the paper.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

from genbot.generate.tables import TABLES, ClassTable
from genbot.generate.tree import Joint, Link, Shape, Tree
from genbot.generate.variants import Variant

HALF_PI = math.pi / 2
X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def scaled_params(table: ClassTable, variant: Variant) -> dict[str, float]:
    """Apply the variant's single geometry modification to the class's base parameters."""
    params = dict(table.params)
    geometry = variant.geometry
    names = geometry.params or tuple(k for k in params if k not in table.fixed_params)
    for name in names:
        params[name] *= geometry.factor
    return params


def _knee_chain(
    tree: Tree,
    parent: str,
    leg: str,
    knees: int,
    table: ClassTable,
    first_origin: tuple[float, float, float],
    next_origin: tuple[float, float, float],
    calf: Callable[[int], Shape],
    calf_name: Callable[[int], str],
) -> str:
    """Append `knees` knee joints with their calves; returns the last link's name."""
    for i in range(knees):
        name = f"{leg}_knee_joint" if i == 0 else f"{leg}_knee_{i}_joint"
        props = table.joints["knee" if i == 0 else "extra_knee"]
        link = tree.attach(
            Joint(name, parent, calf_name(i), first_origin if i == 0 else next_origin, axis=Y, props=props),
            Link(calf_name(i), table.masses["calf"], [calf(i)]),
        )
        parent = link.name
    return parent


def build_quadruped(p: Mapping[str, float], knees: int, table: ClassTable) -> Tree:
    tree = Tree(Link("trunk", table.masses["trunk"], [Shape("box", (p["trunk_length"], p["trunk_width"], p["trunk_height"]))]))
    for leg in table.legs:
        sx = 1.0 if leg.startswith("front") else -1.0
        sy = 1.0 if leg.endswith("left") else -1.0
        tree.attach(
            Joint(f"{leg}_hip_pitch_joint", "trunk", f"{leg}_hip",
                  (sx * p["trunk_length"] / 2, sy * p["trunk_width"] / 2, 0.0), axis=X, props=table.joints["hip_pitch"]),
            Link(f"{leg}_hip", table.masses["hip"],
                 [Shape("cylinder", (p["hip_length"], p["hip_radius"]), (0.0, sy * p["hip_offset"], 0.0), (HALF_PI, 0.0, 0.0))]),
        )
        thigh_props = table.joints["front_thigh" if sx > 0 else "rear_thigh"]
        tree.attach(
            Joint(f"{leg}_thigh_joint", f"{leg}_hip", f"{leg}_thigh", (0.0, sy * p["thigh_offset"], 0.0), axis=Y, props=thigh_props),
            Link(f"{leg}_thigh", table.masses["thigh"],
                 [Shape("box", (p["thigh_length"], p["thigh_width"], p["thigh_height"]), (0.0, 0.0, -p["thigh_length"] / 2), (0.0, HALF_PI, 0.0))]),
        )
        calf_shape = Shape("cylinder", (p["calf_length"], p["calf_radius"]), (0.008, 0.0, -p["calf_length"] / 2), (0.0, -0.21, 0.0))
        last = _knee_chain(
            tree, f"{leg}_thigh", leg, knees, table,
            first_origin=(0.0, 0.0, -p["thigh_length"]), next_origin=(0.0, 0.0, -p["calf_length"]),
            calf=lambda i: calf_shape, calf_name=lambda i: f"{leg}_calf" if i == 0 else f"{leg}_calf_{i}",
        )
        drop = p["calf_length"] if knees else p["thigh_length"]
        tree.attach(
            Joint(f"{leg}_calflower_joint", last, f"{leg}_calflower", (0.02, 0.0, -drop), (0.0, 0.05, 0.0)),
            Link(f"{leg}_calflower", table.masses["calflower"], [Shape("cylinder", (p["calflower_length"], p["calflower_radius"]))]),
        )
        tree.attach(
            Joint(f"{leg}_calflower1_joint", f"{leg}_calflower", f"{leg}_calflower1", (-0.01, 0.0, -p["calflower_length"]), (0.0, 0.48, 0.0)),
            Link(f"{leg}_calflower1", table.masses["calflower"], [Shape("cylinder", (p["calflower1_length"], p["calflower1_radius"]))]),
        )
        tree.attach(
            Joint(f"{leg}_ankle_joint", f"{leg}_calflower1", f"{leg}_foot", (0.0, 0.0, -p["calflower1_length"])),
            Link(f"{leg}_foot", table.masses["foot"], [Shape("sphere", (p["foot_radius"],))]),
        )
    return tree


def build_hexapod(p: Mapping[str, float], knees: int, table: ClassTable) -> Tree:
    tree = Tree(Link("trunk", table.masses["trunk"], [Shape("box", (p["trunk_length"], p["trunk_width"], p["trunk_height"]))]))
    radius = (max(p["trunk_length"], p["trunk_width"]) + p["joint_offset"]) / 2
    for i, leg in enumerate(table.legs):
        angle = math.radians(30.0 + 60.0 * i)  # leg_1 front-left ... leg_6 front-right
        tree.attach(
            Joint(f"{leg}_hip_joint", "trunk", f"{leg}_hip", (radius * math.cos(angle), radius * math.sin(angle), 0.0),
                  (0.0, 0.0, angle), axis=Z, props=table.joints["hip"]),
            Link(f"{leg}_hip", table.masses["hip"], [Shape("sphere", (p["hip_radius"],))]),
        )
        tree.attach(
            Joint(f"{leg}_thigh_joint", f"{leg}_hip", f"{leg}_thigh", (0.0, 0.0, 0.0), axis=Y, props=table.joints["thigh"]),
            Link(f"{leg}_thigh", table.masses["thigh"],
                 [Shape("cylinder", (p["thigh_length"], p["thigh_radius"]), (p["thigh_length"] / 2, 0.0, 0.0), (0.0, HALF_PI, 0.0))]),
        )
        calf_shape = Shape("cylinder", (p["calf_length"], p["calf_radius"]), (p["calf_length"] / 2, 0.0, 0.0), (0.0, HALF_PI, 0.0))
        last = _knee_chain(
            tree, f"{leg}_thigh", leg, knees, table,
            first_origin=(p["thigh_length"], 0.0, 0.0), next_origin=(p["calf_length"], 0.0, 0.0),
            calf=lambda i: calf_shape, calf_name=lambda i: f"{leg}_calf" if i == 0 else f"{leg}_calf_{i}",
        )
        reach = p["calf_length"] if knees else p["thigh_length"]
        tree.attach(
            Joint(f"{leg}_ankle_joint", last, f"{leg}_foot", (reach, 0.0, 0.0)),
            Link(f"{leg}_foot", table.masses["foot"], [Shape("sphere", (p["foot_radius"],))]),
        )
    return tree


SHOULDER_TILT = 0.43633


def build_humanoid(p: Mapping[str, float], knees: int, table: ClassTable) -> Tree:
    m, j, spacing = table.masses, table.joints, p["joint_offset"]
    tree = Tree(Link("pelvis", m["pelvis"], [Shape("sphere", (p["pelvis_radius"],))]))
    torso_z = p["pelvis_radius"] + p["torso_height"] / 2 + 0.05
    tree.attach(
        Joint("torso_joint", "pelvis", "torso_link", (0.0, 0.0, 0.0), axis=Z, props=j["torso"]),
        Link("torso_link", m["torso"], [Shape("box", (p["torso_length"], p["torso_width"], p["torso_height"]), (0.0, 0.0, torso_z))]),
    )
    tree.attach(
        Joint("neck_joint", "torso_link", "head_link", (0.0, 0.0, p["torso_height"] / 2 + p["head_radius"] + 0.4)),
        Link("head_link", m["head"], [Shape("sphere", (p["head_radius"],))]),
    )
    for side in table.legs:
        sy = 1.0 if side == "left" else -1.0
        # A torso wider than the H1 shoulder mount pushes the shoulders out and up (released-code note 1.4).
        if p["torso_width"] / 2 > p["shoulder_lateral"]:
            shoulder = (0.0055, sy * (p["torso_width"] / 2 + 0.02535), p["shoulder_height"] + 0.05)
        else:
            shoulder = (0.0055, sy * p["shoulder_lateral"], p["shoulder_height"])
        arm = [
            (Joint(f"{side}_shoulder_pitch_joint", "torso_link", f"{side}_shoulder_pitch_link", shoulder,
                   (sy * SHOULDER_TILT, 0.0, 0.0), axis=Y, props=j["shoulder_pitch"]),
             Link(f"{side}_shoulder_pitch_link", m["shoulder_pitch"], [Shape("cylinder", (0.04, 0.03), (0.0, -sy * 0.05, 0.0))])),
            (Joint(f"{side}_shoulder_roll_joint", f"{side}_shoulder_pitch_link", f"{side}_shoulder_roll_link",
                   (-0.0055, sy * 0.0565, -0.0165), (-sy * SHOULDER_TILT, 0.0, 0.0), axis=X, props=j[f"{side}_shoulder_roll"]),
             Link(f"{side}_shoulder_roll_link", m["shoulder_roll"], [Shape("cylinder", (0.01, 0.04), (0.0, 0.0, -0.04))])),
            (Joint(f"{side}_shoulder_yaw_joint", f"{side}_shoulder_roll_link", f"{side}_shoulder_yaw_link",
                   (0.0, 0.0, -0.1343), axis=Z, props=j[f"{side}_shoulder_yaw"]),
             Link(f"{side}_shoulder_yaw_link", m["shoulder_yaw"], [Shape("cylinder", (0.15, 0.04), (0.0, 0.0, -0.11))])),
            (Joint(f"{side}_elbow_joint", f"{side}_shoulder_yaw_link", f"{side}_elbow_link", (0.0185, 0.0, -0.198),
                   axis=Y, props=j["elbow"]),
             Link(f"{side}_elbow_link", m["elbow"], [Shape("cylinder", (p["lower_arm_length"], p["lower_arm_radius"]),
                                                          (p["lower_arm_length"] + 0.035, 0.0, 0.0), (0.0, HALF_PI, 0.0))])),
        ]
        for joint, link in arm:
            tree.attach(joint, link)
    for side in table.legs:
        sy = 1.0 if side == "left" else -1.0
        tree.attach(
            Joint(f"{side}_hip_yaw_joint", "pelvis", f"{side}_hip_yaw_link", (0.0, sy * p["hip_lateral"], -p["hip_drop"]),
                  axis=Z, props=j["hip_yaw"]),
            Link(f"{side}_hip_yaw_link", m["hip_yaw"], [Shape("cylinder", (p["hip_yaw_length"], p["hip_yaw_radius"]), (0.02, 0.0, 0.0))]),
        )
        tree.attach(
            Joint(f"{side}_hip_roll_joint", f"{side}_hip_yaw_link", f"{side}_hip_roll_link", (p["hip_roll_forward"], 0.0, 0.0),
                  axis=X, props=j["hip_roll"]),
            Link(f"{side}_hip_roll_link", m["hip_roll"], [Shape("cylinder", (p["hip_roll_length"], p["hip_roll_radius"]), (0.0, sy * 0.06, 0.0))]),
        )
        tree.attach(
            Joint(f"{side}_hip_pitch_joint", f"{side}_hip_roll_link", f"{side}_thigh_link", (0.0, sy * spacing / 2, 0.0),
                  axis=Y, props=j["hip_pitch"]),
            Link(f"{side}_thigh_link", m["thigh"], [Shape("cylinder", (p["thigh_length"], p["thigh_radius"]), (0.0, 0.0, -p["thigh_length"]))]),
        )
        # Humanoid calves split one calf length over the knees; every knee adds `spacing` (released-code note 1.4).
        segment = p["calf_length"] / knees if knees else 0.0
        last = _knee_chain(
            tree, f"{side}_thigh_link", side, knees, table,
            first_origin=(0.0, 0.0, -p["thigh_length"] - spacing), next_origin=(0.0, 0.0, -segment - spacing),
            calf=lambda i: Shape("cylinder", (segment, p["calf_radius"]), (0.0, 0.0, -segment if i == 0 else -segment / 2)),
            calf_name=lambda i: f"{side}_calf_link" if i == 0 else f"{side}_calf_{i}_link",
        )
        drop = (segment if knees else p["thigh_length"]) + spacing
        foot = p["foot_length"]
        tree.attach(
            Joint(f"{side}_ankle_joint", last, f"{side}_foot", (0.0, 0.0, -drop), axis=Y, props=j["ankle"]),
            Link(f"{side}_foot", m["foot"], [Shape("box", (foot, p["foot_width"], p["foot_height"]), (foot / 4, 0.0, -foot / 4))]),
        )
    return tree


BUILDERS: dict[str, Callable[[Mapping[str, float], int, ClassTable], Tree]] = {
    "quadruped": build_quadruped,
    "hexapod": build_hexapod,
    "humanoid": build_humanoid,
}


def build_tree(variant: Variant) -> Tree:
    table = TABLES[variant.robot_class]
    return BUILDERS[variant.robot_class](scaled_params(table, variant), variant.knees, table)
