"""The paper's generation tables as data (App. A.1, B, Tables 4-7), one entry per class.

Everything a builder needs to know about a class lives here: base link sizes and masses
(Table 4), motor and joint properties (Table 5), variation lists in the authors' enumeration
order (Table 6, released-code note 1.2), nominal poses (Table 7, released-code note 1.6) and the PD gains and
action scales of App. A.1. Builders in `morphology.py` only place links; they never hold numbers
that a researcher might want to vary.

Where the paper and the released code disagree, the paper wins (e.g. dog knee torque 45.43 Nm,
hexapod 100 Nm, quadruped hip mass 1.152 kg); where the paper is silent, the released code's
value is used (exact link sizes the paper rounds, the 0-knee nominal poses, hard-coded offsets).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

CLASSES: tuple[str, ...] = ("humanoid", "quadruped", "hexapod")
"""Class order of the paper's tables; also the order of `index.json`."""


@dataclass(frozen=True)
class JointProps:
    """Hard limits (rad), max torque (N m) and max velocity (rad/s) of one joint type (Table 5)."""

    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass(frozen=True)
class GeometryVariant:
    """One geometry modification: multiply `params` (or every scalable parameter) by `factor`."""

    kind: str
    factor: float
    params: tuple[str, ...] = ()  # empty = every scalable parameter ("scale_all")

    @property
    def name(self) -> str:
        return f"{self.kind}_{self.factor:g}"


@dataclass(frozen=True)
class JointLimitVariant:
    """Software knee-limit restriction of the first knee of `legs` by `factor` (released-code note 1.7)."""

    legs: tuple[str, ...]
    factor: float

    @property
    def name(self) -> str:
        return "none" if not self.legs else f"{'+'.join(self.legs)}_{self.factor:g}"


@dataclass(frozen=True)
class ClassTable:
    """All per-class generation data."""

    name: str
    legs: tuple[str, ...]
    params: Mapping[str, float]
    """Base geometry in metres; keys not in `fixed_params` are scaled by `scale_all`."""
    fixed_params: frozenset[str]
    masses: Mapping[str, float]
    joints: Mapping[str, JointProps]
    geometry_variants: tuple[GeometryVariant, ...]
    joint_limit_variants: tuple[JointLimitVariant, ...]
    nominal: tuple[tuple[str, float], ...]
    """Ordered (regex, angle) rules: the first pattern found (case-insensitively) in a joint name wins.
    Written to match both GenBot names and common vendor names (Unitree's `FL_calf_joint`), so
    the same table gives the nominal pose of generated and imported robots."""
    nominal_no_knee: tuple[tuple[str, float], ...]
    kp: float
    kd: float
    action_scale: float
    armature: float
    self_collision: bool
    trunk: str
    feet_regex: str
    """Foot bodies of generated robots (imported robots find theirs by geometry or `--feet`)."""
    foot_pairs: tuple[tuple[int, int], ...]
    """Left/right foot index pairs (symmetry and feet-distance rewards)."""

    def geometry_variants_for(self, knees: int) -> tuple[GeometryVariant, ...]:
        """0-knee robots have no calf, so the calf-length variants are skipped (released-code note 1.2)."""
        if knees == 0:
            return tuple(g for g in self.geometry_variants if g.kind != "lengthen_calf")
        return self.geometry_variants

    def joint_limit_variants_for(self, knees: int) -> tuple[JointLimitVariant, ...]:
        """0-knee robots have no knee to restrict: only the unrestricted variant."""
        return self.joint_limit_variants[:1] if knees == 0 else self.joint_limit_variants


KNEE_COUNTS: tuple[int, ...] = (0, 1, 2, 3)
KNEE_LIMIT_FACTORS: tuple[float, ...] = (0.6, 0.2)


def _length_variants(kind: str, params: tuple[str, ...]) -> tuple[GeometryVariant, ...]:
    return tuple(GeometryVariant(kind, f, params) for f in (1.6, 1.2, 0.8, 0.4))


def _geometry_variants(foot: tuple[str, ...], torso: tuple[str, ...] = ()) -> tuple[GeometryVariant, ...]:
    """Index order of the released generator (released-code note 1.2): all, thigh, calf, [torso], foot."""
    variants = (
        GeometryVariant("scale_all", 1.0),
        GeometryVariant("scale_all", 1.2),
        GeometryVariant("scale_all", 0.8),
        *_length_variants("lengthen_thigh", ("thigh_length",)),
        *_length_variants("lengthen_calf", ("calf_length",)),
    )
    if torso:
        variants += _length_variants("scale_torso", torso)
    return variants + (GeometryVariant("scale_foot_size", 2.0, foot),)


def _joint_limit_variants(legs: tuple[tuple[str, ...], ...]) -> tuple[JointLimitVariant, ...]:
    out = [JointLimitVariant((), 1.0)]
    for leg in legs:
        out += [JointLimitVariant(leg, f) for f in KNEE_LIMIT_FACTORS]
    return tuple(out)


_RO = MappingProxyType

QUADRUPED = ClassTable(
    name="quadruped",
    legs=("front_left", "front_right", "rear_left", "rear_right"),
    params=_RO(
        {
            "trunk_length": 0.3762, "trunk_width": 0.0935, "trunk_height": 0.114,
            "hip_length": 0.04, "hip_radius": 0.046,
            "thigh_length": 0.213, "thigh_width": 0.0245, "thigh_height": 0.034,
            "calf_length": 0.12, "calf_radius": 0.013,
            "foot_radius": 0.022,
            # Lower-calf links of the Go2 template; hard-coded in the released generator.
            "calflower_length": 0.065, "calflower_radius": 0.011,
            "calflower1_length": 0.03, "calflower1_radius": 0.0155,
            "hip_offset": 0.08, "thigh_offset": 0.0955,
        }
    ),
    fixed_params=frozenset(
        {"calflower_length", "calflower_radius", "calflower1_length", "calflower1_radius", "hip_offset", "thigh_offset"}
    ),
    masses=_RO({"trunk": 6.921, "hip": 1.152, "thigh": 1.152, "calf": 0.154, "calflower": 0.0, "foot": 0.04}),
    joints=_RO(
        {
            "hip_pitch": JointProps(-1.05, 1.05, 23.7, 30.1),
            "front_thigh": JointProps(-1.57, 3.49, 23.7, 30.1),
            "rear_thigh": JointProps(-0.52, 4.53, 23.7, 30.1),
            "knee": JointProps(-2.72, -0.84, 45.43, 15.7),
            "extra_knee": JointProps(-1.57, 1.57, 45.43, 15.7),
        }
    ),
    geometry_variants=_geometry_variants(foot=("foot_radius",)),
    joint_limit_variants=_joint_limit_variants((("front_left",), ("front_right",), ("rear_left",), ("rear_right",))),
    nominal=(
        (r"knee_\d", 0.0),
        (r"(^(fl|rl)_|left).*hip", 0.1),
        (r"(^(fr|rr)_|right).*hip", -0.1),
        (r"(^f[lr]_|front).*thigh", 0.8),
        (r"(^r[lr]_|rear|hind).*thigh", 1.0),
        (r"knee|calf", -1.5),
    ),
    nominal_no_knee=(
        (r"(^(fl|rl)_|left).*hip", 0.1),
        (r"(^(fr|rr)_|right).*hip", -0.1),
        (r"", 0.0),
    ),
    kp=20.0, kd=0.5, action_scale=0.3, armature=0.005,
    self_collision=False,
    trunk="trunk",
    feet_regex=r".*_foot",
    foot_pairs=((0, 1), (2, 3)),
)

HEXAPOD = ClassTable(
    name="hexapod",
    legs=tuple(f"leg_{i}" for i in range(1, 7)),
    params=_RO(
        {
            "trunk_length": 0.8, "trunk_width": 0.5, "trunk_height": 0.1,
            "hip_radius": 0.05,
            "thigh_length": 0.22, "thigh_radius": 0.03,
            "calf_length": 0.22, "calf_radius": 0.025,
            "foot_radius": 0.03,
            "joint_offset": 0.3,  # widens the leg mounting circle beyond the trunk
        }
    ),
    fixed_params=frozenset(),
    masses=_RO({"trunk": 6.921, "hip": 0.678, "thigh": 1.152, "calf": 0.154, "foot": 0.04}),
    joints=_RO(
        {
            "hip": JointProps(-1.57, 1.57, 100.0, 30.0),
            "thigh": JointProps(-1.57, 1.57, 100.0, 30.0),
            "knee": JointProps(-1.57, 1.57, 100.0, 30.0),
            "extra_knee": JointProps(-1.57, 1.57, 100.0, 30.0),
        }
    ),
    geometry_variants=_geometry_variants(foot=("foot_radius",)),
    # The middle legs 2 and 5 are never restricted (released-code note 1.2).
    joint_limit_variants=_joint_limit_variants((("leg_1",), ("leg_3",), ("leg_4",), ("leg_6",))),
    nominal=((r"knee_\d", 0.0), (r"hip", 0.0), (r"thigh", 0.79), (r"knee|calf", 0.79)),
    nominal_no_knee=((r"hip", 0.0), (r"thigh", 0.79)),
    kp=25.0, kd=0.5, action_scale=0.3, armature=0.005,
    self_collision=False,
    trunk="trunk",
    feet_regex=r".*_foot",
    foot_pairs=((0, 5), (1, 4), (2, 3)),
)

HUMANOID = ClassTable(
    name="humanoid",
    legs=("left", "right"),
    params=_RO(
        {
            "pelvis_radius": 0.05,
            "torso_length": 0.08, "torso_width": 0.26, "torso_height": 0.18,
            "head_radius": 0.05,
            "lower_arm_length": 0.1, "lower_arm_radius": 0.04,
            "hip_yaw_length": 0.02, "hip_yaw_radius": 0.01,
            "hip_roll_length": 0.01, "hip_roll_radius": 0.02,
            "thigh_length": 0.2, "thigh_radius": 0.05,
            "calf_length": 0.2, "calf_radius": 0.05,
            "foot_length": 0.28, "foot_width": 0.03, "foot_height": 0.024,
            "joint_offset": 0.2,  # knee/ankle spacing and hip-pitch lateral offset
            # Hard-coded H1-like offsets of the released generator (not scaled).
            "hip_lateral": 0.13, "hip_drop": 0.1742, "hip_roll_forward": 0.039468,
            "shoulder_lateral": 0.15535, "shoulder_height": 0.42999,
        }
    ),
    fixed_params=frozenset({"hip_lateral", "hip_drop", "hip_roll_forward", "shoulder_lateral", "shoulder_height"}),
    masses=_RO(
        {
            "pelvis": 5.39, "torso": 17.789, "head": 0.1,
            "shoulder_pitch": 1.033, "shoulder_roll": 0.793, "shoulder_yaw": 0.839, "elbow": 0.723,
            "hip_yaw": 2.244, "hip_roll": 2.232, "thigh": 4.152, "calf": 1.721, "foot": 0.474,
        }
    ),
    joints=_RO(
        {
            "torso": JointProps(-2.35, 2.35, 200.0, 23.0),
            "shoulder_pitch": JointProps(-2.87, 2.87, 40.0, 9.0),
            "left_shoulder_roll": JointProps(-0.34, 3.11, 40.0, 9.0),
            "right_shoulder_roll": JointProps(-3.11, 0.34, 40.0, 9.0),
            "left_shoulder_yaw": JointProps(-1.30, 4.45, 18.0, 20.0),
            "right_shoulder_yaw": JointProps(-4.45, 1.30, 18.0, 20.0),
            "elbow": JointProps(-1.25, 2.61, 18.0, 20.0),
            "hip_yaw": JointProps(-0.43, 0.43, 200.0, 23.0),
            "hip_roll": JointProps(-0.43, 0.43, 200.0, 23.0),
            "hip_pitch": JointProps(-3.10, 2.50, 200.0, 23.0),
            "knee": JointProps(-0.26, 2.00, 300.0, 14.0),
            "extra_knee": JointProps(-1.57, 1.57, 300.0, 14.0),
            "ankle": JointProps(-0.87, 0.52, 40.0, 9.0),
        }
    ),
    geometry_variants=_geometry_variants(
        foot=("foot_length",), torso=("torso_length", "torso_width", "torso_height")
    ),
    joint_limit_variants=_joint_limit_variants((("left",), ("left", "right"), ("right",))),
    nominal=((r"knee_\d", 0.0), (r"hip_pitch", -0.4), (r"knee", 0.8), (r"ankle", -0.4), (r"", 0.0)),
    nominal_no_knee=((r"", 0.0),),
    kp=60.0, kd=2.0, action_scale=0.75, armature=0.01,
    self_collision=True,
    trunk="pelvis",
    feet_regex=r".*_foot",
    foot_pairs=((0, 1),),
)

TABLES: Mapping[str, ClassTable] = _RO({t.name: t for t in (HUMANOID, QUADRUPED, HEXAPOD)})
