"""MuJoCo whiteboard-survey scene built with ``mujoco.MjSpec``: PR2 + table + board + tags + marker.

What the scene contains (positions from a :class:`lfud.plugins.tasks.whiteboard_survey.task.TaskConfiguration`, torso frame):

* the PR2 from its robot description (:class:`lfud.robot.RobotDescription` ``pr2``: its URDF with the
  MuJoCo compiler block of :func:`mujoco_urdf_text`), every body gravity-compensated
  (``gravcomp = 1``) and every joint held by the backend's joint controller (the arm of the
  description follows trajectories from its home pose; torso, head, right arm and laser stay at
  :data:`BODY_POSE`);
* a table, the whiteboard lying on it, three checkbox squares drawn on the board with their
  labels printed to their right and their ArUco tags (``DICT_4X4_50``, ids and sizes from the
  task's tag table, :data:`lfud.plugins.tasks.whiteboard_survey.task.TAGS`) one inch to their
  left, and the marker holder with its tag on the front face;
* the red marker, a free body. It is held in the holder by the weld equality
  ``marker_in_holder`` and, once grasped, in the gripper by the weld ``marker_in_gripper``
  (physics grasp by weld: finger–marker contacts are disabled, the backend toggles the welds);
* the marker's felt tip on a preloaded spring (slide joint, :data:`TIP_STIFFNESS`), so pressing
  the pen on the board gives a bounded, realistic force (~1 N) and an open-loop replay of the
  recorded (measured) joints still touches the board;
* :data:`NUM_INK_DOTS` flat red "ink" discs parked under the floor, moved by the backend to the
  pen's contact points so the drawn X shows in renders;
* the head RGB-D camera ``head_rgbd`` on ``wide_stereo_optical_frame``: 640×480 by default,
  Kinect-v1-like fx = fy = 525 px (vertical field of view from that focal length).

Collision groups (contype / conaffinity bits): robot 1 / 2 (no self-collision), environment
(table, board) 2 / 5, marker 4 / 2 (touches table and board only, not the fingers), holder
8 / 1 (touches the robot only, so the marker sits inside it). Shadows are off (90 % of render
time on software GL). Tag and label textures are PNG files in a cache directory
(``$LFUD_CACHE_DIR`` or ``~/.cache/lfud``), never in the repository.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import mujoco
import numpy as np

from lfud.geometry import compose_poses, wxyz_to_xyzw, xyzw_to_wxyz
from lfud.robot import RobotDescription
from lfud.plugins.tasks.whiteboard_survey.task import (
    BOARD_HALF_SIZE,
    CHECKBOX_LABELS,
    CHECKBOX_SIDE,
    HOLDER_HALF_SIZE,
    OBJECT_NAMES,
    TABLE_TOP_Z,
    TAG_IN_OBJECT,
    TAG_THICKNESS,
    TaskConfiguration,
)

#: Joint positions (rad, m) of the robot's other joints at the start: torso up 0.25 m; head looking
#: down-left at the work area; right arm tucked. The arm's start is the description's home (the PR2's
#: left arm raised to the side, out of the camera's view).
BODY_POSE: dict[str, float] = {
    "torso_lift_joint": 0.25,
    "head_pan_joint": 0.42,
    "head_tilt_joint": 0.88,
    "laser_tilt_mount_joint": 0.0,
    "r_shoulder_pan_joint": -1.6,
    "r_shoulder_lift_joint": 1.2,
    "r_upper_arm_roll_joint": -1.5,
    "r_elbow_flex_joint": -1.8,
    "r_forearm_roll_joint": 0.0,
    "r_wrist_flex_joint": -0.5,
    "r_wrist_roll_joint": 0.0,
}
#: The left-gripper finger joints (all follow ``l_gripper_l_finger_joint`` with multiplier 1 in the URDF).
GRIPPER_JOINTS: tuple[str, ...] = (
    "l_gripper_l_finger_joint",
    "l_gripper_r_finger_joint",
    "l_gripper_l_finger_tip_joint",
    "l_gripper_r_finger_tip_joint",
    "l_gripper_l_parallel_root_joint",
    "l_gripper_r_parallel_root_joint",
)
#: Finger joint angle (rad) of a fully open gripper (gripper opening 1.0).
GRIPPER_OPEN_ANGLE = 0.548
#: Finger angle (rad) at which the closing fingers meet the marker barrel.
GRIPPER_ON_MARKER_ANGLE = 0.10

#: Marker geometry (m): barrel radius, total length (tip to cap end), grasp point below the cap end.
MARKER_RADIUS = 0.009
MARKER_LENGTH = 0.13
MARKER_GRASP_BELOW_TOP = 0.03
#: Depth (m) of the marker's tip below the holder's top when it rests in the holder.
MARKER_INSERTION = 0.055
#: Felt-tip spring: travel (m), stiffness (N/m), preload (N) at full extension.
TIP_TRAVEL = 0.004
TIP_STIFFNESS = 300.0
TIP_PRELOAD = 0.6
#: Sliding friction coefficient of the felt tip on the whiteboard (the board's geom has priority).
MARKER_BOARD_FRICTION = 0.15
#: Pre-allocated ink discs.
NUM_INK_DOTS = 400
INK_RADIUS = 0.0025

#: Offset (m) of the head RGB-D camera along the optical axis of ``wide_stereo_optical_frame``.
HEAD_CAMERA_FORWARD = 0.06

#: Pose of a tag's box geom in the tag frame (the geom is centred half a thickness behind the face).
TAG_GEOM_IN_TAG = np.array([0.0, 0.0, -TAG_THICKNESS / 2, 0.0, 0.0, 0.0, 1.0])

_TABLE_HALF = (0.36, 0.6, 0.02)
_TABLE_CENTER_XY_TORSO = (0.75, 0.2)
_GROUP_ROBOT = (1, 2)
_GROUP_ENV = (2, 5)
_GROUP_MARKER = (4, 2)
_GROUP_HOLDER = (8, 1)


#: The ``<mujoco>`` compiler block a URDF needs to load as this scene's robot: ``balanceinertia`` fixes
#: the PR2's invalid ``sensor_mount_link`` inertia; ``fusestatic=false`` keeps every link as a body, so
#: frames such as ``l_gripper_tool_frame`` exist; ``discardvisual`` is turned off again in
#: :func:`_robot_spec`, once the URDF is read, or the scene's non-colliding geoms (tags, ink) would be dropped.
MUJOCO_COMPILER_BLOCK = '<mujoco><compiler strippath="false" balanceinertia="true" fusestatic="false" discardvisual="true"/></mujoco>'


def mujoco_urdf_text(robot: RobotDescription) -> str:
    """The robot's URDF (``package://`` URIs made absolute, :meth:`~lfud.robot.RobotDescription.source_text`)
    with :data:`MUJOCO_COMPILER_BLOCK`, as ``mujoco.MjSpec.from_string`` reads it.

    Raises:
        ValueError: the description's source is not a URDF (this scene is built around the PR2's URDF).
    """
    if robot.source_format != "urdf":
        raise ValueError(f"the whiteboard-survey scene loads its robot from a URDF; robot {robot.name!r} has a {robot.source_format} source")
    return re.sub(r"(<robot\b[^>]*>)", r"\1" + MUJOCO_COMPILER_BLOCK, robot.source_text(), count=1)


def start_pose(robot: RobotDescription) -> dict[str, float]:
    """Joint positions (rad, m) of the start pose by joint name: :data:`BODY_POSE` and the arm at the
    description's home."""
    return {**BODY_POSE, **{name: float(q) for name, q in zip(robot.joint_names, robot.home)}}


def kinect_fovy_degrees(height: int, focal_px: float = 525.0) -> float:
    """Vertical field of view (deg) giving focal length ``focal_px`` at image ``height`` px."""
    return float(np.degrees(2.0 * np.arctan(0.5 * height / focal_px)))


def cache_dir() -> Path:
    """Directory for generated textures (``$LFUD_CACHE_DIR`` or ``~/.cache/lfud``), created on demand."""
    root = Path(os.environ.get("LFUD_CACHE_DIR", Path.home() / ".cache" / "lfud")) / "textures"
    root.mkdir(parents=True, exist_ok=True)
    return root


@functools.cache
def tag_texture_file(tag_id: int) -> Path:
    """PNG of ArUco ``DICT_4X4_50`` marker ``tag_id``: 400 px black square + 100 px white quiet zone
    each side (so the black square is 2/3 of the printed face)."""
    path = cache_dir() / f"aruco_4x4_50_id{tag_id}_600px.png"
    if not path.exists():
        dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
        img = cv2.aruco.generateImageMarker(dictionary, tag_id, 400, borderBits=1)
        img = cv2.copyMakeBorder(img, 100, 100, 100, 100, cv2.BORDER_CONSTANT, value=255)
        _atomic_write_png(path, cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    return path


@functools.cache
def label_texture_file(text: str) -> Path:
    """PNG (300×120 px, black text on white) of a checkbox label."""
    path = cache_dir() / f"label_{text}.png"
    if not path.exists():
        img = np.full((120, 300, 3), 255, np.uint8)
        (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 2.2, 5)
        cv2.putText(img, text, ((300 - w) // 2, (120 + h) // 2), cv2.FONT_HERSHEY_SIMPLEX, 2.2, (0, 0, 0), 5, cv2.LINE_AA)
        _atomic_write_png(path, img)
    return path


def _atomic_write_png(path: Path, img: np.ndarray) -> None:
    # Several processes may build scenes at once: each writes a private file, then renames it.
    from lfud.files import atomic_output

    with atomic_output(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"could not write texture {tmp}")


@dataclass(frozen=True)
class SceneIndex:
    """Ids and addresses the backend needs, resolved once per compiled model."""

    arm_qpos: np.ndarray  #: (J,) qpos addresses of the description's arm joints, in its order
    arm_dof: np.ndarray  #: (J,) dof addresses of the arm joints
    gripper_qpos: np.ndarray  #: (6,) qpos addresses of GRIPPER_JOINTS
    gripper_dof: np.ndarray
    robot_qpos: np.ndarray  #: qpos addresses of every robot joint (all hinge/slide)
    robot_dof: np.ndarray
    start_qpos: np.ndarray  #: (nq,) full start state, see :func:`start_qpos`
    marker_qpos: int  #: address of the marker's free joint (7 numbers)
    marker_dof: int
    marker_body: int
    tool_body: int
    tool_site: int
    pen_tip_site: int
    grasp_site: int
    pen_tip_geom: int
    board_geom: int
    holder_eq: int
    gripper_eq: int
    ink_geoms: np.ndarray  #: (NUM_INK_DOTS,) geom ids
    tag_geoms: dict[str, int]  #: object name -> tag geom id
    camera: int
    torso_body: int
    torso_in_world: np.ndarray  #: (7,) pose of the base link (torso_lift_link) in the world at the start pose


@functools.cache
def torso_in_world(robot: RobotDescription) -> np.ndarray:
    """``(7,)`` world pose of the robot's base link (the PR2's ``torso_lift_link``) at :func:`start_pose`
    (the robot base is fixed)."""
    spec = mujoco.MjSpec.from_string(mujoco_urdf_text(robot))
    model = spec.compile()
    data = mujoco.MjData(model)
    for name, value in start_pose(robot).items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_kinematics(model, data)
    body = data.body(robot.base_link)
    return np.concatenate([body.xpos, wxyz_to_xyzw(body.xquat)])


def _to_world(robot: RobotDescription, pose_torso: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(pos (3,), quat wxyz (4,))`` in the world of a torso-frame pose ``(7,)``."""
    world = compose_poses(torso_in_world(robot), pose_torso)
    return world[:3], xyzw_to_wxyz(world[3:])


def build_scene(
    config: TaskConfiguration,
    robot: RobotDescription,
    tags: Mapping[str, Mapping[str, Any]],
    *,
    width: int = 640,
    height: int = 480,
    gravity: bool = True,
    timestep: float = 0.002,
) -> tuple[mujoco.MjModel, SceneIndex]:
    """Compile the scene for ``config``.

    Args:
        config: where board, checkboxes and holder are (torso frame).
        robot: the PR2's description (its URDF, base and tool links, arm joints and home).
        tags: the task's tag table, object name -> ``{"id": ArUco DICT_4X4_50 id, "size": black square's side (m)}``
            (:attr:`lfud.plugins.tasks.whiteboard_survey.task.WhiteboardSurvey.tags`).
        width, height: head-camera image size (px); also the offscreen buffer size (at least 640×480).
        gravity: Earth gravity on (the robot is gravity-compensated; a released marker falls).
        timestep: physics step (s).
    Returns:
        The compiled model and the :class:`SceneIndex` of its named parts.
    """
    tags = _check_tags(tags)
    spec = _robot_spec(robot, width=width, height=height, gravity=gravity, timestep=timestep)
    world = spec.worldbody
    _add_room(spec)
    _add_table(robot, world)
    _add_board(robot, world, config)
    _add_tag_materials(spec, tags)
    tag_geom_names = _add_checkboxes(robot, spec, config, tags) | _add_holder(robot, world, config, tags)  # object name -> its tag's geom
    _add_marker(robot, world, config)
    _add_ink_discs(world)
    _add_tool_site_and_camera(robot, spec, height)
    _add_marker_welds(robot, spec, timestep)
    model = spec.compile()
    model.light_castshadow[:] = 0
    return model, _index(robot, model, tag_geom_names)


def _check_tags(tags: Mapping[str, Mapping[str, Any]]) -> dict[str, tuple[int, float]]:
    """``(id, size)`` of every object's tag, from the tag table (one row per object of :data:`OBJECT_NAMES`)."""
    missing = [name for name in OBJECT_NAMES if name not in tags]
    if missing:
        raise ValueError(f"the tag table lacks {missing}; every object of {OBJECT_NAMES} carries a tag")
    out = {}
    for name in OBJECT_NAMES:
        row = tags[name]
        if not isinstance(row, Mapping) or not {"id", "size"} <= set(row):
            raise ValueError(f"tags[{name!r}] must have 'id' and 'size' (m), got {row!r}")
        out[name] = (int(row["id"]), float(row["size"]))
    return out


def _robot_spec(robot: RobotDescription, *, width: int, height: int, gravity: bool, timestep: float) -> mujoco.MjSpec:
    """The PR2 from its URDF with the scene's options: every body gravity-compensated, every geom in the robot's
    collision group, no URDF gripper equalities."""
    spec = mujoco.MjSpec.from_string(mujoco_urdf_text(robot))
    spec.compiler.discardvisual = False  # else the non-colliding tag/ink geoms are dropped
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -9.81] if gravity else [0.0, 0.0, 0.0]
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.quality.shadowsize = 0

    # MuJoCo 4 turns the URDF's gripper <mimic> tags into joint equalities; one of them
    # (r_parallel_root = -l_finger) contradicts its own joint range. The backend drives every
    # finger joint itself, so they are removed.
    for eq in list(spec.equalities):
        if eq.type == mujoco.mjtEq.mjEQ_JOINT:
            spec.delete(eq)
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = _GROUP_ROBOT
    for joint in spec.joints:
        joint.armature = 0.01  # regularises the light finger / roll links under stiff control
    return spec


def _add_room(spec: mujoco.MjSpec) -> None:
    """Two lights and a checkered floor."""
    world = spec.worldbody
    world.add_light(name="sun", pos=[0.4, 0.3, 2.8], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    world.add_light(name="fill", pos=[-1.0, 1.0, 2.5], dir=[0.5, -0.3, -1], diffuse=[0.3, 0.3, 0.3], castshadow=False)
    spec.add_texture(name="floor_grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.55, 0.55, 0.58], rgb2=[0.5, 0.5, 0.53], width=256, height=256)
    spec.add_material(name="floor", textures=["", "floor_grid"], texrepeat=[8, 8], reflectance=0.0)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1], material="floor",
                   contype=_GROUP_ENV[0], conaffinity=_GROUP_ENV[1])


def _add_table(robot: RobotDescription, world: mujoco.MjsBody) -> None:
    """The table, its top surface at :data:`lfud.plugins.tasks.whiteboard_survey.task.TABLE_TOP_Z` in the torso frame."""
    top_pos, _ = _to_world(robot, np.array([*_TABLE_CENTER_XY_TORSO, TABLE_TOP_Z, 0, 0, 0, 1.0]))
    table = world.add_body(name="table", pos=top_pos)
    table.add_geom(name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(_TABLE_HALF), pos=[0, 0, -_TABLE_HALF[2]],
                   rgba=[0.55, 0.38, 0.22, 1], contype=_GROUP_ENV[0], conaffinity=_GROUP_ENV[1])
    leg_h = (top_pos[2] - 2 * _TABLE_HALF[2]) / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            table.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.025, leg_h],
                           pos=[sx * (_TABLE_HALF[0] - 0.04), sy * (_TABLE_HALF[1] - 0.04), -2 * _TABLE_HALF[2] - leg_h],
                           rgba=[0.4, 0.28, 0.16, 1], contype=0, conaffinity=0)


def _add_board(robot: RobotDescription, world: mujoco.MjsBody, config: TaskConfiguration) -> None:
    """The whiteboard and its frame; body frame = board pose (centre of the writing surface)."""
    pos, quat = _to_world(robot, config.board_pose)
    board = world.add_body(name="whiteboard", pos=pos, quat=quat)
    board.add_geom(name="board", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(BOARD_HALF_SIZE), pos=[0, 0, -BOARD_HALF_SIZE[2]],
                   rgba=[0.97, 0.97, 0.97, 1], contype=_GROUP_ENV[0], conaffinity=_GROUP_ENV[1], priority=1,
                   friction=[MARKER_BOARD_FRICTION, 0.005, 0.0001])
    frame_w = 0.012
    for sx, sy, hx, hy in ((1, 0, frame_w / 2, BOARD_HALF_SIZE[1]), (0, 1, BOARD_HALF_SIZE[0], frame_w / 2)):
        for sign in (-1, 1):
            board.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, BOARD_HALF_SIZE[2] + 0.002],
                           pos=[sign * sx * (BOARD_HALF_SIZE[0] + hx), sign * sy * (BOARD_HALF_SIZE[1] + hy), -BOARD_HALF_SIZE[2] + 0.002],
                           rgba=[0.6, 0.6, 0.65, 1], contype=0, conaffinity=0)


def _add_tag_materials(spec: mujoco.MjSpec, tags: dict[str, tuple[int, float]]) -> None:
    """A texture and a material ``tag<id>`` per object's ArUco tag."""
    for obj in OBJECT_NAMES:
        tid = tags[obj][0]
        spec.add_texture(name=f"tag{tid}", type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(tag_texture_file(tid)))
        spec.add_material(name=f"tag{tid}", textures=["", f"tag{tid}"], specular=0.0, shininess=0.0, reflectance=0.0)


def _add_checkboxes(robot: RobotDescription, spec: mujoco.MjSpec, config: TaskConfiguration,
                    tags: dict[str, tuple[int, float]]) -> dict[str, str]:
    """The checkbox squares drawn on the board, each with its tag and its label (texture and material added here).
    Returns the tag geoms' names (object name -> geom name)."""
    world = spec.worldbody
    tag_geom_names: dict[str, str] = {}
    line_half = 0.001
    for label in CHECKBOX_LABELS:
        box_pose = config.checkbox_poses[label]
        pos, quat = _to_world(robot, box_pose)
        box = world.add_body(name=f"{label}_box", pos=pos, quat=quat)
        half = CHECKBOX_SIDE / 2
        for ex, ey, hx, hy in ((half, 0, line_half, half + line_half), (0, half, half + line_half, line_half)):
            for sign in (-1, 1):
                box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, 0.0002], pos=[sign * ex, sign * ey, 0.0002],
                             rgba=[0.05, 0.05, 0.05, 1], contype=0, conaffinity=0)
        obj = f"{label}_box"
        tag = TAG_IN_OBJECT[obj]
        tag_id, size = tags[obj]
        face = size * 1.5  # the printed face: black square + quiet zone (tag_texture_file)
        tag_geom_names[obj] = f"{obj}_tag"
        geom_pose = compose_poses(tag, TAG_GEOM_IN_TAG)
        box.add_geom(name=f"{obj}_tag", type=mujoco.mjtGeom.mjGEOM_BOX, size=[face / 2, face / 2, TAG_THICKNESS / 2],
                     pos=geom_pose[:3], quat=xyzw_to_wxyz(geom_pose[3:]), material=f"tag{tag_id}", contype=0, conaffinity=0)
        spec.add_texture(name=f"label_{label}", type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(label_texture_file(label)))
        spec.add_material(name=f"label_{label}", textures=["", f"label_{label}"], specular=0.0, shininess=0.0)
        # Label printed to the box's right (-y), readable from the robot: image x along -y, image up along +x.
        # (geom x = image right = -y of the box, geom y = image up = +x: the tag's rotation.)
        box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03125, 0.0125, 0.0003], pos=[0, -(half + 0.008 + 0.03125), 0.0003],
                     quat=xyzw_to_wxyz(tag[3:]), material=f"label_{label}", contype=0, conaffinity=0)
    return tag_geom_names


def _add_holder(robot: RobotDescription, world: mujoco.MjsBody, config: TaskConfiguration,
                tags: dict[str, tuple[int, float]]) -> dict[str, str]:
    """The marker holder with its tag on the front face; body frame at the base centre, the marker sits in a
    (visual) hole through its top. Returns its tag geom's name (object name -> geom name)."""
    pos, quat = _to_world(robot, config.holder_pose)
    holder = world.add_body(name="marker_holder", pos=pos, quat=quat)
    hx, hy, hz = HOLDER_HALF_SIZE
    holder.add_geom(name="holder", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz], pos=[0, 0, hz],
                    rgba=[0.2, 0.35, 0.75, 1], contype=_GROUP_HOLDER[0], conaffinity=_GROUP_HOLDER[1])
    holder.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[MARKER_RADIUS + 0.003, 0.0005], pos=[0, 0, 2 * hz + 0.0005],
                    rgba=[0.05, 0.05, 0.08, 1], contype=0, conaffinity=0)
    tag = TAG_IN_OBJECT["marker_holder"]
    tag_id, size = tags["marker_holder"]
    face = size * 1.5
    geom_pose = compose_poses(tag, TAG_GEOM_IN_TAG)
    holder.add_geom(name="marker_holder_tag", type=mujoco.mjtGeom.mjGEOM_BOX, size=[face / 2, face / 2, TAG_THICKNESS / 2],
                    pos=geom_pose[:3], quat=xyzw_to_wxyz(geom_pose[3:]), material=f"tag{tag_id}",
                    contype=0, conaffinity=0)
    return {"marker_holder": "marker_holder_tag"}


def _add_marker(robot: RobotDescription, world: mujoco.MjsBody, config: TaskConfiguration) -> None:
    """The marker, a free body resting in its holder: body frame at the barrel centre, z along the barrel
    towards the cap (tip at -L/2)."""
    marker_pose = compose_poses(config.holder_pose, marker_rest_in_holder())
    pos, quat = _to_world(robot, marker_pose)
    marker = world.add_body(name="marker", pos=pos, quat=quat)
    marker.add_freejoint(name="marker_free")
    half_len = MARKER_LENGTH / 2
    marker.add_geom(name="marker_barrel", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[MARKER_RADIUS, half_len - 0.012],
                    pos=[0, 0, 0.004], rgba=[0.8, 0.1, 0.1, 1], mass=0.015,
                    contype=_GROUP_MARKER[0], conaffinity=_GROUP_MARKER[1])
    marker.add_geom(name="marker_cap", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[MARKER_RADIUS + 0.0008, 0.012],
                    pos=[0, 0, half_len - 0.012], rgba=[0.15, 0.15, 0.15, 1], mass=0.003, contype=0, conaffinity=0)
    marker.add_geom(name="marker_cone", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.005, 0.004],
                    pos=[0, 0, -half_len + 0.0115], rgba=[0.85, 0.05, 0.05, 1], mass=0.001, contype=0, conaffinity=0)
    # The felt tip: the only geom whose board contacts count as ink. It sits on a preloaded spring
    # (a slide joint along the barrel) so the pen presses with a realistic, bounded force and a
    # position-controlled replay of recorded joints still touches the board.
    tip = marker.add_body(name="marker_tip", pos=[0, 0, -half_len + 0.006])
    tip.add_joint(name="marker_tip_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[0.0, TIP_TRAVEL],
                  stiffness=TIP_STIFFNESS, springref=-TIP_PRELOAD / TIP_STIFFNESS, damping=2.0, armature=0.0)
    tip.add_geom(name="pen_tip", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.0025, 0.0035],
                 pos=[0, 0, -0.006 + 0.0035 + 0.0025], rgba=[0.8, 0.0, 0.0, 1], mass=0.005,
                 contype=_GROUP_MARKER[0], conaffinity=_GROUP_MARKER[1])
    marker.add_site(name="pen_tip", pos=[0, 0, -half_len])
    marker.add_site(name="marker_grasp", pos=[0, 0, half_len - MARKER_GRASP_BELOW_TOP])


def _add_ink_discs(world: mujoco.MjsBody) -> None:
    """:data:`NUM_INK_DOTS` ink discs parked under the floor (the backend moves them to the pen's contacts)."""
    ink = world.add_body(name="ink")
    for i in range(NUM_INK_DOTS):
        ink.add_geom(name=f"ink{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[INK_RADIUS, 0.0002], pos=[0, 0, -1.0 - 0.001 * i],
                     rgba=[0.8, 0.02, 0.02, 1], contype=0, conaffinity=0)


def _add_tool_site_and_camera(robot: RobotDescription, spec: mujoco.MjSpec, height: int) -> None:
    """The ``tool`` site on the tool frame and the head RGB-D camera ``head_rgbd``."""
    spec.body(robot.tool_link).add_site(name="tool")
    # Optical frame: z forward, y down; a MuJoCo camera looks along -z with y up, hence the 180° about x.
    # Mounted HEAD_CAMERA_FORWARD ahead of the stereo frame (like a Kinect on the head) so the head shell stays out of view.
    spec.body("wide_stereo_optical_frame").add_camera(name="head_rgbd", pos=[0, 0, HEAD_CAMERA_FORWARD], quat=[0, 1, 0, 0],
                                                       fovy=kinect_fovy_degrees(height))


def _add_marker_welds(robot: RobotDescription, spec: mujoco.MjSpec, timestep: float) -> None:
    """The welds holding the marker in its holder (active) and in the gripper (switched on at a grasp)."""
    # Weld data: anchor (3, on body2) = 0, relpose of body2 in body1 computed by the compiler at
    # the build pose (holder) or set by the backend at the grasp (gripper).
    for name, body1, active in (("marker_in_holder", "marker_holder", True), ("marker_in_gripper", robot.tool_link, False)):
        eq = spec.add_equality(name=name, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                               name1=body1, name2="marker", active=active)
        eq.data = np.zeros_like(np.asarray(eq.data))
        eq.data[10] = 1.0  # torquescale
        # Stiff weld (time constant 2 physics steps): a grasped marker must not swivel in the hand
        # when the tip drags on the board.
        eq.solref = [2 * timestep, 1.0]
        eq.solimp = [0.99, 0.999, 0.001, 0.5, 2.0]


def start_qpos(robot: RobotDescription, model: mujoco.MjModel) -> np.ndarray:
    """``(nq,)`` the start state: :func:`start_pose`, gripper open, marker in its holder.

    (``qpos0`` itself must stay the URDF reference, since MuJoCo measures hinge angles from it.)
    """
    qpos = model.qpos0.copy()
    for name, value in start_pose(robot).items():
        qpos[model.joint(name).qposadr[0]] = value
    for name in GRIPPER_JOINTS:
        qpos[model.joint(name).qposadr[0]] = GRIPPER_OPEN_ANGLE
    return qpos


def marker_rest_in_holder() -> np.ndarray:
    """``(7,)`` pose of the marker body (barrel centre, z to the cap) in the holder frame at rest."""
    tip_z = 2 * HOLDER_HALF_SIZE[2] - MARKER_INSERTION
    return np.array([0.0, 0.0, tip_z + MARKER_LENGTH / 2, 0.0, 0.0, 0.0, 1.0])


def marker_grasp_point_in_holder() -> np.ndarray:
    """``(3,)`` the marker's grasp point (on its axis, below the cap end) in the holder frame at rest."""
    rest = marker_rest_in_holder()
    return rest[:3] + np.array([0.0, 0.0, MARKER_LENGTH / 2 - MARKER_GRASP_BELOW_TOP])


def _index(robot: RobotDescription, model: mujoco.MjModel, tag_geom_names: dict[str, str]) -> SceneIndex:
    def jnt(name):
        return model.joint(name)

    marker_joints = {jnt("marker_free").id, jnt("marker_tip_slide").id}
    robot_joints = [j for j in range(model.njnt) if j not in marker_joints
                    and int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]
    marker_joint = jnt("marker_free")
    return SceneIndex(
        arm_qpos=np.array([jnt(n).qposadr[0] for n in robot.joint_names]),
        arm_dof=np.array([jnt(n).dofadr[0] for n in robot.joint_names]),
        gripper_qpos=np.array([jnt(n).qposadr[0] for n in GRIPPER_JOINTS]),
        gripper_dof=np.array([jnt(n).dofadr[0] for n in GRIPPER_JOINTS]),
        robot_qpos=model.jnt_qposadr[robot_joints].copy(),
        robot_dof=model.jnt_dofadr[robot_joints].copy(),
        start_qpos=start_qpos(robot, model),
        marker_qpos=int(marker_joint.qposadr[0]),
        marker_dof=int(marker_joint.dofadr[0]),
        marker_body=model.body("marker").id,
        tool_body=model.body(robot.tool_link).id,
        tool_site=model.site("tool").id,
        pen_tip_site=model.site("pen_tip").id,
        grasp_site=model.site("marker_grasp").id,
        pen_tip_geom=model.geom("pen_tip").id,
        board_geom=model.geom("board").id,
        holder_eq=model.equality("marker_in_holder").id,
        gripper_eq=model.equality("marker_in_gripper").id,
        ink_geoms=np.array([model.geom(f"ink{i}").id for i in range(NUM_INK_DOTS)]),
        tag_geoms={obj: model.geom(name).id for obj, name in tag_geom_names.items()},
        camera=model.camera("head_rgbd").id,
        torso_body=model.body(robot.base_link).id,
        torso_in_world=torso_in_world(robot),
    )
