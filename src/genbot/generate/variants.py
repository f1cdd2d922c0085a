"""The GenBot-1K enumeration: robot index <-> (knees, joint-limit variant, geometry variant).

Reproduces the authors' nested loops exactly (released-code note 1.2): knee count outermost,
then joint-limit variant, then geometry variant, so index `quadruped/8` is the Go2-like robot
and the paper's Table 8 test indices select the same robots as in the paper.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from genbot.errors import GenbotError
from genbot.generate.tables import CLASSES, KNEE_COUNTS, TABLES, GeometryVariant, JointLimitVariant


_ID = re.compile(r"^(humanoid|quadruped|hexapod)/(\d+)$")


@dataclass(frozen=True, order=True)
class RobotId:
    """A GenBot-1K robot's name. Every conversion goes through it: `quadruped/0008` as text (ids,
    zoo ids, JSON), `quadruped_0008` inside a file name, `<root>/quadruped/0008` as a folder."""

    robot_class: str
    index: int

    @classmethod
    def parse(cls, text: str) -> RobotId:
        """`quadruped/8` or `quadruped/0008`; a clear error for anything else or out of range."""
        match = _ID.match(text.strip())
        if not match:
            raise GenbotError(f"robot id {text!r}: expected CLASS/INDEX with CLASS one of {', '.join(CLASSES)}")
        robot_class, index = match.group(1), int(match.group(2))
        if index >= class_size(robot_class):
            raise GenbotError(f"robot id {text!r}: {robot_class} indices are 0..{class_size(robot_class) - 1}")
        return cls(robot_class, index)

    def __str__(self) -> str:
        return f"{self.robot_class}/{self.index:04d}"

    @property
    def id(self) -> str:
        return str(self)

    @property
    def slug(self) -> str:
        return f"{self.robot_class}_{self.index:04d}"

    def folder(self, root: Path) -> Path:
        return root / self.robot_class / f"{self.index:04d}"


@dataclass(frozen=True)
class Variant:
    """One GenBot-1K robot's place in the enumeration."""

    robot_class: str
    index: int
    knees: int
    joint_limit_index: int
    geometry: GeometryVariant
    geometry_index: int  # position in the class's full geometry list (not the 0-knee subset)

    @property
    def robot_id(self) -> RobotId:
        return RobotId(self.robot_class, self.index)

    @property
    def id(self) -> str:
        return str(self.robot_id)

    @property
    def joint_limit(self) -> JointLimitVariant:
        return TABLES[self.robot_class].joint_limit_variants[self.joint_limit_index]


REFERENCE_INDEX: dict[str, int] = {"quadruped": 8, "hexapod": 8, "humanoid": 12}
"""The Go2-/H1-like "GT" robots: 1 knee, no limit, scale 1.0 (released-code note 1.2). All are test robots."""


@cache
def enumerate_class(robot_class: str) -> tuple[Variant, ...]:
    table = TABLES[robot_class]
    out: list[Variant] = []
    for knees in KNEE_COUNTS:
        for jl_index, _ in enumerate(table.joint_limit_variants_for(knees)):
            for geometry in table.geometry_variants_for(knees):
                out.append(
                    Variant(
                        robot_class, len(out), knees, jl_index, geometry, table.geometry_variants.index(geometry)
                    )
                )
    return tuple(out)


def all_variants() -> list[Variant]:
    return [v for c in CLASSES for v in enumerate_class(c)]


def class_size(robot_class: str) -> int:
    return len(enumerate_class(robot_class))


def is_id(text: str) -> bool:
    """Whether `text` has the shape of a GenBot id (CLASS/INDEX), as opposed to a robot file path."""
    return bool(_ID.match(text.strip()))


def parse_id(text: str) -> Variant:
    """`quadruped/8` or `quadruped/0008` -> its Variant; a clear error for anything else."""
    rid = RobotId.parse(text)
    return enumerate_class(rid.robot_class)[rid.index]
