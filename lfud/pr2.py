"""The PR2 robot description shipped by example-robot-data, and the fixes it needs to load.

One place for every workaround (environment.md §4.1, §4.3): absolute mesh paths, the MuJoCo
compiler block, and the ``<transmission>`` elements that pytorch-kinematics cannot parse.
"""

from __future__ import annotations

import functools
import importlib.metadata
import re
from pathlib import Path

_ROBOTS_SUBDIR = "cmeel.prefix/share/example-robot-data/robots"
_PACKAGE_PREFIX = "package://example-robot-data/robots/"

#: The frame every pose in the project is expressed in.
BASE_LINK = "torso_lift_link"
#: The arm the project uses, and its joints in the order used everywhere (state vectors, IK).
ARM_JOINTS = (
    "l_shoulder_pan_joint",
    "l_shoulder_lift_joint",
    "l_upper_arm_roll_joint",
    "l_elbow_flex_joint",
    "l_forearm_roll_joint",
    "l_wrist_flex_joint",
    "l_wrist_roll_joint",
)
TOOL_FRAME = "l_gripper_tool_frame"


@functools.cache
def robots_dir() -> Path:
    """Absolute path of example-robot-data's ``robots/`` directory."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as err:  # pragma: no cover - install problem
        raise RuntimeError("example-robot-data is not installed; it ships the PR2 URDF (pip install example-robot-data==6.0.0)") from err
    path = Path(dist.locate_file(_ROBOTS_SUBDIR))
    if not (path / "pr2_description").is_dir():
        raise RuntimeError(f"example-robot-data is installed but {path / 'pr2_description'} is missing")
    return path


def urdf_path() -> Path:
    """Path of the PR2 URDF file."""
    return robots_dir() / "pr2_description" / "urdf" / "pr2.urdf"


@functools.cache
def urdf_text(*, strip_transmissions: bool = False) -> str:
    """The PR2 URDF with ``package://`` mesh URIs replaced by absolute paths.

    Args:
        strip_transmissions: drop ``<transmission>`` elements (pytorch-kinematics' bundled
            urdf_parser_py raises ``ParseError`` on the PR2's ones).
    """
    text = urdf_path().read_text()
    text = text.replace(_PACKAGE_PREFIX, str(robots_dir()) + "/")
    if strip_transmissions:
        text = re.sub(r"<transmission\b.*?</transmission>", "", text, flags=re.DOTALL)
    return text


def mujoco_urdf_text() -> str:
    """The URDF with the ``<mujoco>`` compiler block MuJoCo needs to load it.

    ``balanceinertia`` fixes the invalid inertia of ``sensor_mount_link``; ``fusestatic=false``
    keeps every link as a body so frames such as ``l_gripper_tool_frame`` exist. After
    ``MjSpec.from_string`` set ``spec.compiler.discardvisual = False`` if geoms without
    collision are added later (they would be discarded otherwise).
    """
    block = '<mujoco><compiler strippath="false" balanceinertia="true" fusestatic="false" discardvisual="true"/></mujoco>'
    return re.sub(r"(<robot\b[^>]*>)", r"\1" + block, urdf_text(), count=1)
