"""The whole GenBot-1K, generated once per session: every robot compiles, stands on the floor, holds."""

import json

import mujoco
import numpy as np
import pytest

from genbot.generate.dataset import generate, generator_fingerprint, urdf_joint_count
from genbot.generate.geometry import collision_geoms
from genbot.generate.variants import REFERENCE_INDEX


def _robots(out):
    index = json.loads((out / "index.json").read_text())
    for row in index["robots"]:
        folder = out / row["class"] / f"{row['index']:04d}"
        yield row, folder, json.loads((folder / "robot.json").read_text())


def test_index_lists_every_robot_with_split(dataset):
    out, report = dataset
    index = json.loads((out / "index.json").read_text())
    assert len(index["robots"]) == 1012
    assert sum(r["split"] == "test" for r in index["robots"]) == 204
    assert report.joint_counts()["quadruped"] == {8: 8, 12: 108, 16: 108, 20: 108}
    assert report.joint_counts()["humanoid"] == {17: 12, 19: 112, 21: 112, 23: 112}
    for cls, i in REFERENCE_INDEX.items():
        row = next(r for r in index["robots"] if r["id"] == f"{cls}/{i:04d}")
        assert row["split"] == "test" and row["knees_per_leg"] == 1


def test_every_mjcf_and_urdf_compiles_with_the_same_joints(dataset):
    out, _ = dataset
    for row, folder, meta in _robots(out):
        model = mujoco.MjModel.from_xml_path(str(folder / "robot.xml"))
        hinges = int((model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE).sum())
        assert hinges == meta["num_joints"] == row["num_joints"] == model.nu
        assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
        assert urdf_joint_count((folder / "robot.urdf").read_text()) == hinges, row["id"]


def test_nominal_pose_touches_floor_without_penetration(dataset):
    out, _ = dataset
    for row, folder, meta in _robots(out):
        model = mujoco.MjModel.from_xml_path(str(folder / "robot.xml"))
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        fromto = np.zeros(6)
        dist = {g: mujoco.mj_geomDistance(model, data, floor, g, 0.1, fromto) for g in collision_geoms(model)}
        assert min(dist.values()) > -0.005, row["id"]
        feet = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f) for f in meta["foot_bodies"]]
        foot_dist = min(d for g, d in dist.items() if model.geom_bodyid[g] in feet)
        assert foot_dist < 0.001, row["id"]
        assert abs(data.qpos[2] - meta["spawn_height"]) < 1e-5  # MJCF stores 6 significant digits


def test_hold_is_finite_and_sag_is_reported(dataset):
    out, report = dataset
    per_class = report.per_class()
    assert all(row["non_finite"] == 0 for row in per_class.values())
    assert set(per_class) == {"humanoid", "quadruped", "hexapod"}
    stored = json.loads((out / "generation_report.json").read_text())["per_class"]
    assert stored == per_class


def test_hold_simulation_really_holds_a_stiff_robot(dataset):
    """The reference hexapod stands on its PD gains: its trunk ends near its spawn height."""
    out, report = dataset
    row = next(r for r in report.rows if r["id"] == "hexapod/0008")
    assert row["hold_finite"] and not row["sagged"] and row["hold_final_height"] > 0.8 * 0.40


def test_metadata_is_complete(dataset):
    out, _ = dataset
    meta = json.loads((out / "quadruped" / "0020" / "robot.json").read_text())
    for key in ("id", "class", "index", "knees_per_leg", "geometry_variant", "joint_limit_variant", "joint_names",
                "nominal", "lower", "upper", "soft_lower", "soft_upper", "max_torque", "max_velocity", "kp", "kd",
                "action_scale", "foot_bodies", "spawn_height", "bbox_min", "bbox_max", "total_mass",
                "joint_descriptors", "general_constants", "split"):
        assert key in meta, key
    assert meta["id"] == "quadruped/0020" and meta["restricted_joints"] == {"front_left_knee_joint": 0.6}
    k = meta["joint_names"].index("front_left_knee_joint")
    lo, hi, q = meta["lower"][k], meta["upper"][k], meta["nominal"][k]
    assert meta["soft_lower"][k] == pytest.approx(0.6 * lo + 0.4 * q)
    assert meta["soft_upper"][k] == pytest.approx(0.6 * hi + 0.4 * q)
    assert np.array(meta["joint_descriptors"]).shape == (12, 18)
    assert len(meta["general_constants"]) == 11
    assert meta["kp"] == 20 and meta["kd"] == 0.5 and meta["action_scale"] == 0.3
    assert meta["max_torque"][k] == 45.43  # paper Table 5, not the released 23.5


def test_rerun_resumes_and_rebuilds_only_what_is_missing(dataset, tmp_path):
    out, _ = dataset
    from genbot.generate.variants import parse_id

    variants = [parse_id("quadruped/8"), parse_id("hexapod/3")]
    small = tmp_path / "small"
    generate(small, variants, jobs=1)
    first = (small / "quadruped" / "0008" / "robot.json").stat().st_mtime_ns
    (small / "hexapod" / "0003" / "robot.json").unlink()
    report = generate(small, variants, jobs=1)
    assert (small / "quadruped" / "0008" / "robot.json").stat().st_mtime_ns == first
    assert (small / "hexapod" / "0003" / "robot.json").exists()
    assert len(report.rows) == 2
    assert json.loads((small / "index.json").read_text())["generator"] == generator_fingerprint()
    assert not list(small.rglob("*.tmp"))
