"""Import any robot from a GenBot id, a URDF or an MJCF, into the same RobotModel as generated ones.

URDF: visuals are dropped (their meshes are often absent), fixed-joint links are kept as bodies
(feet are frequently fixed links), and a free joint is added to the root, which MuJoCo's URDF
compiler would otherwise weld to the world. Feet are the lowest leaf links at the nominal pose
unless named; the class follows from the foot count unless given; the nominal pose comes from
`--nominal` or the class's rules. Descriptors are then computed exactly as for generated robots.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from genbot.errors import GenbotError
from genbot.generate import mjcf
from genbot.generate.description import RobotDescription, nominal_pose, set_pose
from genbot.generate.geometry import aabb, collision_geoms
from genbot.generate.robot import RobotModel, build_robot
from genbot.generate.tables import TABLES
from genbot.generate.variants import parse_id

CLASS_BY_FEET = {2: "humanoid", 4: "quadruped", 6: "hexapod"}
FOOT_TOLERANCE = 0.02  # m above the lowest point that still counts as "on the floor"


def parse_assignments(text: str | None, what: str) -> dict[str, float]:
    """`name=value,name=value` -> dict, with a clear error naming the option."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise GenbotError(f"{what} {item!r}: expected NAME=NUMBER") from None
    return out


def _hinge_names(model: mujoco.MjModel) -> list[str]:
    kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    return [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] in kinds]


def _leaf_bodies(model: mujoco.MjModel) -> list[int]:
    parents = set(model.body_parentid[1:].tolist())
    return [b for b in range(1, model.nbody) if b not in parents and len(collision_geoms(model, np.array([b])))]


def find_feet(model: mujoco.MjModel, joint_names: list[str], nominal: list[float]) -> list[str]:
    """Leaf bodies whose lowest collision point at the nominal pose is within FOOT_TOLERANCE of the lowest."""
    data = mujoco.MjData(model)
    set_pose(model, data, joint_names, nominal, 0.0)
    lowest = {b: aabb(model, data, collision_geoms(model, np.array([b])))[0][2] for b in _leaf_bodies(model)}
    if not lowest:
        raise GenbotError("no leaf link with collision geometry: pass --feet NAME,NAME,...")
    floor = min(lowest.values())
    return [model.body(b).name for b, z in lowest.items() if z <= floor + FOOT_TOLERANCE]


def _parse_xml(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise GenbotError(f"robot file {path}: not well-formed XML ({e})") from None


def _urdf_limits(root: ET.Element, path: Path) -> dict[str, tuple[float, float, float, float]]:
    limits = {}
    for joint in root.iter("joint"):
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "prismatic"):
            continue
        limit = joint.find("limit")
        name = joint.get("name")
        if limit is None or limit.get("effort") is None or limit.get("velocity") is None:
            raise GenbotError(f"URDF {path}: joint {name!r} has no <limit effort=... velocity=...>")
        try:
            lo, hi = (-math.pi, math.pi) if kind == "continuous" else (float(limit.get("lower", 0)), float(limit.get("upper", 0)))
            limits[name] = (lo, hi, float(limit.get("effort")), float(limit.get("velocity")))
        except ValueError:
            raise GenbotError(f"URDF {path}: joint {name!r} has a <limit> value that is not a number") from None
    return limits


def _urdf_spec(path: Path, root: ET.Element) -> mujoco.MjSpec:
    if root.tag != "robot":
        raise GenbotError(f"URDF {path}: root element is <{root.tag}>, expected <robot>")
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension, "compiler", fusestatic="false", discardvisual="true", inertiafromgeom="false",
        meshdir=str(path.parent.resolve()),
    )
    try:
        return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    except Exception as e:  # mujoco raises ValueError with the parser's message
        raise GenbotError(f"URDF {path}: MuJoCo cannot load it ({str(e).strip().splitlines()[0]})") from None


def _root_body(spec: mujoco.MjSpec, path: Path) -> mujoco.MjsBody:
    roots = [b for b in spec.worldbody.bodies]
    if len(roots) != 1:
        raise GenbotError(f"robot file {path}: expected one root body under the world, found {len(roots)}")
    return roots[0]


def _prepare(spec: mujoco.MjSpec, root: mujoco.MjsBody) -> None:
    """Free-floating base, GenBot physics settings and a floor (unless the file brings one)."""
    if not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in root.joints):
        root.add_freejoint(name="root")
    mjcf.apply_sim_options(spec)
    if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in spec.worldbody.geoms):
        mjcf.add_floor(spec)


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as e:
        raise GenbotError(f"robot file {path}: MuJoCo cannot compile it ({str(e).strip().splitlines()[0]})") from None


def import_robot(
    source: str,
    feet: list[str] | None = None,
    nominal: dict[str, float] | None = None,
    robot_class: str | None = None,
    max_velocity: float | None = None,
    max_torque: float | None = None,
) -> RobotModel:
    """A RobotModel from a GenBot id, a URDF or an MJCF path. `max_velocity` / `max_torque` fill in
    the limits an MJCF does not carry (no velocity limits; a joint without actuator or force range)."""
    if re.match(r"^[a-z]+/\d+$", source) and not Path(source).exists():
        return build_robot(parse_id(source))
    if not source.strip():
        raise GenbotError("robot '': empty; expected a GenBot id (CLASS/INDEX, e.g. quadruped/8) or a .urdf / MJCF .xml file")
    path = Path(source)
    if not path.exists():
        raise GenbotError(f"robot {source}: no such file, and not a GenBot id (CLASS/INDEX)")
    if path.is_dir():
        raise GenbotError(f"robot {source}: is a folder, expected a .urdf or MJCF .xml file")
    if robot_class is not None and robot_class not in TABLES:
        raise GenbotError(f"--class {robot_class}: expected one of {', '.join(TABLES)}")
    xml_root = _parse_xml(path)
    is_urdf = xml_root.tag == "robot"
    if is_urdf:
        limits = _urdf_limits(xml_root, path)
        if limits:  # checked before MuJoCo reads (and warns about) a NaN
            check_limits(list(limits), *zip(*limits.values()), path)
        spec = _urdf_spec(path, xml_root)
    elif xml_root.tag == "mujoco":
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as e:
            raise GenbotError(f"MJCF {path}: MuJoCo cannot load it ({str(e).strip().splitlines()[0]})") from None
    else:
        raise GenbotError(f"robot file {path}: root element <{xml_root.tag}> is neither URDF <robot> nor MJCF <mujoco>")
    root = _root_body(spec, path)
    _prepare(spec, root)
    model = _compile(spec, path)
    names = _hinge_names(model)
    if not names:
        raise GenbotError(f"robot file {path}: no actuated (revolute/prismatic) joints")

    custom = {model.numeric(i).name: model.numeric(i).data.copy() for i in range(model.nnumeric)}
    texts = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i): bytes(
            model.text_data[model.text_adr[i] : model.text_adr[i] + model.text_size[i] - 1]
        ).decode()
        for i in range(model.ntext)
    }
    robot_class = robot_class or texts.get(mjcf.CLASS_TEXT)
    ids = [model.joint(n).id for n in names]
    if is_urdf:
        lower = [limits[n][0] for n in names]
        upper = [limits[n][1] for n in names]
        torque = [limits[n][2] for n in names]
        velocity = [limits[n][3] for n in names]
    else:
        limited = model.jnt_limited[ids].astype(bool)  # an unlimited hinge turns freely, as a URDF continuous joint
        lower = np.where(limited, model.jnt_range[ids, 0], -math.pi).tolist()
        upper = np.where(limited, model.jnt_range[ids, 1], math.pi).tolist()
        torque = _mjcf_torques(model, names, path, max_torque)
        if mjcf.VELOCITY_NUMERIC in custom:
            velocity = custom[mjcf.VELOCITY_NUMERIC].tolist()
        elif max_velocity is not None:
            velocity = [max_velocity] * len(names)
        else:
            raise GenbotError(f"MJCF {path}: joint velocity limits unknown (MJCF has none): pass --max-velocity")

    check_limits(names, lower, upper, torque, velocity, path)
    nominal = dict(nominal or {})
    unknown = set(nominal) - set(names)
    if unknown:
        raise GenbotError(f"--nominal: no joint named {', '.join(sorted(unknown))} in {path}")
    key = next((k for k in range(model.nkey) if model.key(k).name == "nominal"), None)
    keyframe = model.key_qpos[key][model.jnt_qposadr[ids]].tolist() if key is not None else None

    def pose(cls: str | None) -> list[float]:
        if keyframe is not None and not nominal:
            return keyframe
        rules = tuple((f"^{re.escape(n)}$", v) for n, v in nominal.items())
        return nominal_pose(names, rules + (TABLES[cls].nominal if cls else ((r"", 0.0),)))

    if feet:
        missing = [f for f in feet if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f) < 0]
        if missing:
            raise GenbotError(f"--feet: no link named {', '.join(missing)} in {path}")
    if robot_class is None:
        # Class from the foot count, with feet found at a neutral pose (legs straight).
        found = feet or find_feet(model, names, pose(None))
        robot_class = CLASS_BY_FEET.get(len(found))
        if robot_class is None:
            raise GenbotError(f"robot file {path}: found {len(found)} feet ({', '.join(found)}); pass --class and/or --feet")
    q_nom = pose(robot_class)
    feet = feet or find_feet(model, names, q_nom)

    table = TABLES[robot_class]
    soft_lower = custom.get(mjcf.SOFT_LOWER_NUMERIC, np.asarray(lower)).tolist()
    soft_upper = custom.get(mjcf.SOFT_UPPER_NUMERIC, np.asarray(upper)).tolist()
    desc = RobotDescription(
        name=xml_root.get("name" if is_urdf else "model") or path.stem,
        robot_class=robot_class,
        joint_names=names,
        nominal=[float(q) for q in q_nom],
        lower=lower, upper=upper, soft_lower=soft_lower, soft_upper=soft_upper,
        max_torque=torque, max_velocity=velocity,
        kp=table.kp, kd=table.kd, action_scale=table.action_scale,
        trunk_body=root.name,
        foot_bodies=list(feet),
        restricted_joints={
            n: (shi - slo) / (hi - lo)
            for n, lo, hi, slo, shi in zip(names, lower, upper, soft_lower, soft_upper)
            if (slo, shi) != (lo, hi) and hi > lo
        },
    )
    # Whatever actuators the file had, the environment drives torque motors in policy order.
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    mjcf.add_motors(spec, desc)
    return RobotModel.from_spec(spec, desc)


def check_limits(names: list[str], lower, upper, torque, velocity, path: Path) -> None:
    """Finite position limits with lower < upper and positive, finite torques and velocities: a NaN
    or inverted limit would reach d_j and the PD law silently."""
    for n, lo, hi, t, v in zip(names, lower, upper, torque, velocity):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise GenbotError(f"robot file {path}: joint {n!r} limits ({lo}, {hi}): expected finite numbers with lower < upper")
        if not (math.isfinite(t) and t > 0):
            raise GenbotError(f"robot file {path}: joint {n!r} max torque {t}: expected a positive number")
        if not (math.isfinite(v) and v > 0):
            raise GenbotError(f"robot file {path}: joint {n!r} max velocity {v}: expected a positive number")


def _mjcf_torques(model: mujoco.MjModel, names: list[str], path: Path, fallback: float | None) -> list[float]:
    out = []
    for name in names:
        j = model.joint(name).id
        if model.jnt_actfrclimited[j]:
            out.append(float(model.jnt_actfrcrange[j, 1]))
            continue
        acts = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == j]
        if not acts:
            if fallback is None:
                raise GenbotError(f"MJCF {path}: joint {name!r} has no actuator and no actuatorfrcrange (max torque unknown): pass --max-torque")
            out.append(float(fallback))
            continue
        a = acts[0]
        limit = model.actuator_forcerange[a, 1] if model.actuator_forcelimited[a] else model.actuator_ctrlrange[a, 1]
        out.append(float(limit))
    return out
