"""A robot as a URDF-like kinematic tree: the one in-memory form both writers consume.

Links carry mass and primitive collision shapes; joints carry the child frame relative to the
parent (URDF convention: the child link frame *is* the joint frame). `mjcf.py` and `urdf.py` turn
the same tree into MJCF and URDF, so the two files describe the same robot by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from genbot.generate.tables import JointProps

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    """A primitive. Sizes follow URDF: box (lx, ly, lz) full lengths, sphere (r,), cylinder (length, r)."""

    kind: str
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass
class Link:
    name: str
    mass: float
    shapes: list[Shape] = field(default_factory=list)


@dataclass(frozen=True)
class Joint:
    name: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 0.0, 0.0)
    props: JointProps | None = None  # None = fixed joint

    @property
    def actuated(self) -> bool:
        return self.props is not None


@dataclass
class Tree:
    """Links in depth-first order (root first); joints in the order their child links were added."""

    root: Link
    links: list[Link] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.links:
            self.links.append(self.root)

    def attach(self, joint: Joint, link: Link) -> Link:
        assert joint.child == link.name and any(l.name == joint.parent for l in self.links), joint
        self.links.append(link)
        self.joints.append(joint)
        return link

    @property
    def actuated_joints(self) -> list[Joint]:
        return [j for j in self.joints if j.actuated]


def rpy_to_quat(rpy: Vec3) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) as a MuJoCo (w, x, y, z) quaternion."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def shape_inertia(shape: Shape, mass: float) -> np.ndarray:
    """Principal moments of a solid primitive about its centre, in the shape frame (z = cylinder axis)."""
    if shape.kind == "box":
        x, y, z = shape.size
        return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    if shape.kind == "sphere":
        return np.full(3, 0.4 * mass * shape.size[0] ** 2)
    if shape.kind == "cylinder":
        length, r = shape.size
        side = mass * (3 * r * r + length * length) / 12.0
        return np.array([side, side, 0.5 * mass * r * r])
    raise ValueError(f"unknown shape kind {shape.kind!r}")
