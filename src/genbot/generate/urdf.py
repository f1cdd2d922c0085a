"""Tree -> URDF: the same robot as the MJCF, for tools that speak URDF (Isaac, ROS, PyBullet).

Collision and visual elements carry the same primitives; inertias are those of the MJCF (the
main shape's solid inertia with the link's table mass). Joint limits are the hard limits: the
knee-limit variation is a software layer (released-code note 1.7), recorded in `robot.json`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from genbot.generate.tree import Shape, Tree, shape_inertia


def _fmt(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _geometry(parent: ET.Element, shape: Shape) -> None:
    geometry = ET.SubElement(parent, "geometry")
    if shape.kind == "box":
        ET.SubElement(geometry, "box", size=_fmt(shape.size))
    elif shape.kind == "sphere":
        ET.SubElement(geometry, "sphere", radius=_fmt(shape.size))
    else:
        ET.SubElement(geometry, "cylinder", length=_fmt(shape.size[:1]), radius=_fmt(shape.size[1:]))


def tree_to_urdf(tree: Tree, name: str) -> str:
    robot = ET.Element("robot", name=name)
    for link in tree.links:
        element = ET.SubElement(robot, "link", name=link.name)
        if link.mass > 0:
            main = link.shapes[0]
            inertial = ET.SubElement(element, "inertial")
            ET.SubElement(inertial, "origin", xyz=_fmt(main.xyz), rpy=_fmt(main.rpy))
            ET.SubElement(inertial, "mass", value=_fmt([link.mass]))
            ixx, iyy, izz = shape_inertia(main, link.mass)
            ET.SubElement(inertial, "inertia", ixx=_fmt([ixx]), ixy="0", ixz="0", iyy=_fmt([iyy]), iyz="0", izz=_fmt([izz]))
        for tag in ("visual", "collision"):
            for shape in link.shapes:
                part = ET.SubElement(element, tag)
                ET.SubElement(part, "origin", xyz=_fmt(shape.xyz), rpy=_fmt(shape.rpy))
                _geometry(part, shape)
    for joint in tree.joints:
        element = ET.SubElement(robot, "joint", name=joint.name, type="revolute" if joint.actuated else "fixed")
        ET.SubElement(element, "origin", xyz=_fmt(joint.xyz), rpy=_fmt(joint.rpy))
        ET.SubElement(element, "parent", link=joint.parent)
        ET.SubElement(element, "child", link=joint.child)
        if joint.actuated:
            p = joint.props
            ET.SubElement(element, "axis", xyz=_fmt(joint.axis))
            ET.SubElement(element, "limit", lower=_fmt([p.lower]), upper=_fmt([p.upper]), effort=_fmt([p.effort]), velocity=_fmt([p.velocity]))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
