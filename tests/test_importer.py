"""Robot import from ids, URDF and MJCF; the Go2/H1 descriptors against the facts file (section 2.6)."""

import numpy as np
import pytest

from genbot.errors import GenbotError
from genbot.generate.importer import import_robot
from genbot.generate.robot import build_robot
from genbot.generate.variants import parse_id

from conftest import ROBOTS, shared_file


def test_generated_mjcf_round_trips_exactly(dataset):
    out, _ = dataset
    for rid in ("quadruped/0020", "hexapod/0150", "humanoid/0060", "humanoid/0000"):
        ref = build_robot(parse_id(rid))
        got = import_robot(str(out / rid / "robot.xml"))
        assert got.description.joint_names == ref.description.joint_names
        assert got.description.foot_bodies == ref.description.foot_bodies
        assert got.description.restricted_joints == pytest.approx(ref.description.restricted_joints)
        np.testing.assert_allclose(got.joint_descriptors, ref.joint_descriptors, atol=1e-6)
        np.testing.assert_allclose(got.general_constants, ref.general_constants, atol=1e-6)


def test_generated_urdf_gives_the_same_descriptors_for_unrestricted_robots(dataset):
    out, _ = dataset
    for rid in ("quadruped/0008", "hexapod/0120", "humanoid/0012"):  # joint-limit variant 0
        ref = build_robot(parse_id(rid))
        got = import_robot(str(out / rid / "robot.urdf"))
        assert got.description.robot_class == ref.description.robot_class
        np.testing.assert_allclose(got.joint_descriptors, ref.joint_descriptors, atol=1e-6)
        np.testing.assert_allclose(got.measurements.spawn_height, ref.measurements.spawn_height, atol=1e-9)


def test_go2_urdf():
    robot = import_robot(str(shared_file(ROBOTS / "unitree_go2.urdf")))
    d, dj = robot.description, robot.joint_descriptors
    assert d.robot_class == "quadruped" and d.num_joints == 12 and d.foot_bodies == ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
    assert robot.model.jnt_type[0] == 0  # free joint added to the root
    names = d.joint_names
    assert d.nominal[names.index("FL_hip_joint")] == 0.1 and d.nominal[names.index("RR_thigh_joint")] == 1.0
    assert robot.measurements.mass == pytest.approx(16.087, abs=1e-3)
    fl_thigh = dj[names.index("FL_thigh_joint")]
    # Columns that depend on neither the box approximation nor the actuator config: facts 2.6.
    np.testing.assert_allclose(fl_thigh[3:7], [0, 0.995, 0.100, 0.174], atol=2e-3)
    np.testing.assert_allclose(fl_thigh[9:14], [-0.341, 0.759, -0.6, -0.5, -0.25], atol=2e-3)
    np.testing.assert_allclose(dj[names.index("RL_calf_joint")][9:11], [-0.592, -0.182], atol=2e-3)
    np.testing.assert_allclose(robot.general_constants[[0, 1, 2, 3, 7]], [-0.6, -0.5, -0.25, -0.811, -0.2], atol=2e-3)
    np.testing.assert_allclose(robot.general_constants[8:], [-0.824] * 3, atol=1e-3)  # sphere r 0.022
    assert np.all(np.abs(dj[:, :3]) <= 1.0 + 1e-6)


def test_h1_urdf():
    robot = import_robot(str(shared_file(ROBOTS / "unitree_h1.urdf")))
    d, dj = robot.description, robot.joint_descriptors
    assert d.robot_class == "humanoid" and d.num_joints == 19
    assert d.foot_bodies == ["left_ankle_link", "right_ankle_link"]
    names = d.joint_names
    np.testing.assert_allclose(dj[names.index("left_knee_joint")][6:11], [0.174, -0.4, -0.2, -0.057, 0.446], atol=2e-3)
    np.testing.assert_allclose(dj[names.index("left_shoulder_pitch_joint")][3:6], [0, 0.906, 0.423], atol=2e-3)
    np.testing.assert_allclose(robot.general_constants[[0, 1, 2, 3, 7]], [0.2, 1.0, 0.875, -0.393, 0.267], atol=2e-3)
    np.testing.assert_allclose(robot.general_constants[8:], [0.12, -0.88, -0.904], atol=1e-3)


def test_overrides_feet_and_nominal():
    path = str(shared_file(ROBOTS / "unitree_go2.urdf"))
    robot = import_robot(path, feet=["FL_foot", "FR_foot", "RL_foot", "RR_foot"], nominal={"FL_calf_joint": -1.2})
    assert robot.description.nominal[robot.description.joint_names.index("FL_calf_joint")] == -1.2
    with pytest.raises(GenbotError, match="--feet"):
        import_robot(path, feet=["no_such_link"])
    with pytest.raises(GenbotError, match="--nominal"):
        import_robot(path, nominal={"no_such_joint": 0.0})


@pytest.mark.parametrize(
    "content,match",
    [
        ("<robot name='x'><link name='a'>", "well-formed"),
        ("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint></robot>", "limit"),
        ("<svg/>", "neither URDF"),
        ("<mujoco><worldbody><body><geom size='1'/></body></worldbody><actuator><motor joint='nope'/></actuator></mujoco>", "MuJoCo"),
    ],
)
def test_malformed_files(tmp_path, content, match):
    path = tmp_path / "bad.urdf"
    path.write_text(content)
    with pytest.raises(GenbotError, match=match):
        import_robot(str(path))


def test_limits_that_are_not_finite_inverted_or_not_positive_are_refused(dataset, tmp_path):
    import re

    out, _ = dataset
    urdf = (out / "quadruped" / "0008" / "robot.urdf").read_text()
    cases = {
        "nan": (r'lower="[^"]+"', 'lower="nan"', "limits (nan"),
        "inverted": (r'lower="[^"]+" upper="[^"]+"', 'lower="1.0" upper="-1.0"', "lower < upper"),
        "zero_effort": (r'effort="[^"]+"', 'effort="0"', "max torque 0.0"),
        "negative_velocity": (r'velocity="[^"]+"', 'velocity="-3"', "max velocity -3.0"),
        "text": (r'effort="[^"]+"', 'effort="strong"', "not a number"),
    }
    for name, (pattern, replacement, needle) in cases.items():
        path = tmp_path / f"{name}.urdf"
        text, count = re.subn(pattern, replacement, urdf, count=1)
        assert count == 1, name
        path.write_text(text)
        with pytest.raises(GenbotError, match=re.escape(needle)):
            import_robot(str(path))


def test_an_mjcf_without_torque_limits_takes_max_torque(dataset, tmp_path):
    out, _ = dataset
    xml = (out / "quadruped" / "0008" / "robot.xml").read_text()
    path = tmp_path / "no_torques.xml"
    import re

    bare = re.sub(r"<actuator>.*?</actuator>", "", xml.replace('actuatorfrclimited="true"', 'actuatorfrclimited="false"'), flags=re.S)
    path.write_text(bare)
    with pytest.raises(GenbotError, match="pass --max-torque"):
        import_robot(str(path))
    robot = import_robot(str(path), max_torque=30.0)
    assert robot.description.max_torque == [30.0] * 12
