"""Robot descriptions (data, not constants) and the kinematics built from them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfud.errors import InputError
from lfud.kinematics import ArmKinematics, kinematics_of
from lfud.robot import RobotDescription, RobotDescriptionError, available_robots, check_dataset_robot

PLANAR_URDF = """<robot name="planar">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


def write_planar(tmp_path, **changes) -> str:
    (tmp_path / "planar.urdf").write_text(PLANAR_URDF)
    fields = {"name": "planar", "source": "{format: urdf, file: planar.urdf}", "base_link": "base", "tool_link": "tool",
              "joints": "[shoulder, elbow]", "home": "[0.1, 0.2]", "control": "joint", **changes}
    text = "".join(f"{key}: {value}\n" for key, value in fields.items() if value is not None)
    path = tmp_path / "planar.yaml"
    path.write_text(text)
    return str(path)


def test_the_shipped_robots_load_with_their_limits():
    assert {"pr2", "sawyer"} <= set(available_robots())
    pr2, sawyer = RobotDescription.load("pr2"), RobotDescription.load("sawyer")
    assert pr2.control == "joint" and sawyer.control == "ee" and sawyer.gripper.command == "effort"
    assert pr2.state_names[-1] == "gripper" and len(pr2.state_names) == 8
    limits = {j.name: j for j in pr2.joint_limits()}
    assert limits["l_forearm_roll_joint"].continuous and limits["l_forearm_roll_joint"].upper == pytest.approx(2 * math.pi)
    assert not limits["l_elbow_flex_joint"].continuous and limits["l_elbow_flex_joint"].velocity > 0
    j1 = [j for j in sawyer.joint_limits() if j.name == "right_j1"][0]
    assert (j1.lower, j1.upper, j1.velocity) == pytest.approx((-3.8, -0.5, 1.328))  # MJCF range + the description's velocity


def test_an_unknown_robot_lists_the_available_ones():
    with pytest.raises(RobotDescriptionError, match=r"unknown robot description 'ur5'; available: \[.*'pr2'.*'sawyer'"):
        RobotDescription.load("ur5")


def test_a_users_description_file_gives_working_kinematics(tmp_path):
    """A new arm is one description file: a 2-joint planar arm's FK is the textbook one, and IK with the
    orientation weighted down (it cannot reach any pose) reaches positions."""
    arm = ArmKinematics(RobotDescription.load(write_planar(tmp_path)), rotation_weight=0.01, require_orientation=False)
    assert arm.joint_names == ("shoulder", "elbow") and arm.num_joints == 2
    q = np.array([0.3, -0.7])
    pose = arm.forward(q)
    expected = [0.5 * math.cos(0.3) + 0.3 * math.cos(-0.4), 0.5 * math.sin(0.3) + 0.3 * math.sin(-0.4), 0.0]
    np.testing.assert_allclose(pose[:3], expected, atol=1e-6)  # the source is parsed in float32
    target = arm.forward(np.array([-0.5, 1.1]))
    target[3:] = [0.0, 0.0, 0.0, 1.0]  # an orientation it cannot have at that position
    result = arm.inverse(target, np.array([0.0, 0.5]))
    assert result.converged and result.position_error < 1e-4
    np.testing.assert_allclose(result.q, [-0.5, 1.1], atol=1e-3)
    strict = ArmKinematics(RobotDescription.load(write_planar(tmp_path)))
    assert not strict.inverse(target, np.array([0.0, 0.5])).converged  # full pose required: unreachable


@pytest.mark.parametrize(("changes", "message"), [
    ({"home": "[0.1]"}, r"home must be 2 finite joint values"),
    ({"control": "torque"}, r"control must be one of \('joint', 'ee'\)"),
    ({"joints": "[shoulder, wrist]"}, r"joint 'wrist' is not a joint of .*planar.urdf"),
    ({"source": "{format: urdf, file: missing.urdf}"}, r"source .*missing.urdf does not exist"),
    ({"source": "{format: sdf, file: planar.urdf}"}, r"source.format must be one of \('urdf', 'mjcf'\)"),
    ({"tool_link": None}, r"lacks \['tool_link'\]"),
    ({"colour": "red"}, r"unknown keys \['colour'\]"),
    ({"source": "{format: urdf, distribution: no-such-dist, path: x.urdf}"}, r"Python distribution 'no-such-dist', which is not installed"),
])
def test_a_bad_description_names_the_file_and_the_field(tmp_path, changes, message):
    with pytest.raises(RobotDescriptionError, match=message):
        RobotDescription.load(write_planar(tmp_path, **changes)).joint_limits()


def test_a_link_the_source_lacks_is_named(tmp_path):
    with pytest.raises(RobotDescriptionError, match=r"no chain base -> hand in .*planar.urdf .*check base_link and tool_link"):
        ArmKinematics(RobotDescription.load(write_planar(tmp_path, tool_link="hand")))


def test_a_joint_without_a_velocity_limit_is_refused_by_name(tmp_path):
    (tmp_path / "planar.urdf").write_text(PLANAR_URDF.replace('velocity="2" effort="1"/></joint>\n  <joint name="tip"', 'effort="1"/></joint>\n  <joint name="tip"'))
    path = tmp_path / "planar.yaml"
    path.write_text("name: planar\nsource: {format: urdf, file: planar.urdf}\nbase_link: base\ntool_link: tool\njoints: [shoulder, elbow]\nhome: [0, 0]\n")
    with pytest.raises(RobotDescriptionError, match=r"joint 'elbow' has no velocity limit in planar.urdf; give it in the description's joints"):
        RobotDescription.load(str(path)).joint_limits()
    fresh = tmp_path / "planar2.yaml"  # descriptions are cached per path: the fixed one under a new name
    fresh.write_text(path.read_text().replace("joints: [shoulder, elbow]", "joints: [shoulder, {name: elbow, velocity: 1.5}]"))
    assert [j.velocity for j in RobotDescription.load(str(fresh)).joint_limits()] == [2.0, 1.5]


def test_sawyer_kinematics_from_its_mjcf():
    arm = kinematics_of("sawyer")
    assert arm.joint_names == tuple(f"right_j{k}" for k in range(7))
    home = RobotDescription.load("sawyer").home
    assert arm.within_limits(home)
    pose = arm.forward(home)
    result = arm.inverse(pose, home + 0.05)
    assert result.converged


def test_a_dataset_of_another_robot_is_refused_naming_both():
    check_dataset_robot("pr2", "pr2", "the dataset")
    check_dataset_robot("", "sawyer", "the dataset")  # unknown (older datasets): taken
    with pytest.raises(InputError, match=r"the dataset was recorded with the robot 'pr2', but the backend drives 'sawyer'"):
        check_dataset_robot("pr2", "sawyer", "the dataset")
