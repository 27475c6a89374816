"""The whiteboard-survey task (Niekum 2013): configurations, objects and their tags, the success check, and
the task plugin :class:`WhiteboardSurvey` that gives them to the pipeline (:class:`lfud.task.Task`).

The robot picks a red marker out of its holder and draws an X in the checkbox labelled
"robot" on a survey form lying on a whiteboard, ignoring the "male" and "female" boxes.

Geometry (all poses ``(7,)`` = ``(x, y, z, qx, qy, qz, qw)`` in metres, expressed in the PR2's
``torso_lift_link`` frame, which looks along +x with +y to the robot's left):

* The **whiteboard** lies flat on the table. Its pose is the centre of its top (writing)
  surface; its x axis points away from the robot, y to the robot's left, z up (a yaw only).
* Each **checkbox** is a square of side :data:`CHECKBOX_SIDE` drawn on the board; its pose is
  the centre of the square on the board surface, axes as the board's.
* Each checkbox has a fiducial (ArUco ``DICT_4X4_50``) tag one inch (2.54 cm, edge to edge)
  to its **left as the robot sees it** (+y of the box).
* The **marker holder** is a block standing on the table; its pose is the centre of its base
  (on the table), z up, x pointing away from the robot. Its tag is on its front face (the face
  towards the robot).

**Object poses are tag poses.** What perception reports, and what frame inference uses as
candidate coordinate frames, is the pose of each object's tag: the centre of the tag's black
square, axes in OpenCV's marker convention (x to the right and y up as one looks at the tag, z
out of the tag face). :data:`TAG_IN_OBJECT` gives each tag's fixed pose in its object's frame;
:meth:`TaskConfiguration.tag_poses` composes them. The object (geometry) poses are kept in
:class:`TaskConfiguration` because the scene builder and the success check need them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from lfud.geometry import compose_poses, invert_pose, relative_pose, transform_points
from lfud.task import DemonstrationRequest, SuccessReport

#: The tagged objects, in the order used everywhere (datasets, perception, frame inference).
OBJECT_NAMES: tuple[str, ...] = ("robot_box", "male_box", "female_box", "marker_holder")
#: The checkbox labels printed on the survey form; ``"<label>_box"`` is the object name.
CHECKBOX_LABELS: tuple[str, ...] = ("robot", "male", "female")
#: Task string stored with every demonstration.
TASK_DESCRIPTION = "Pick the red marker out of its holder and draw an X in the checkbox labelled 'robot'."

INCH = 0.0254
#: Side of a checkbox square (m).
CHECKBOX_SIDE = 0.06
#: Side of the black square of a checkbox tag (m); the printed face adds a white quiet zone.
CHECKBOX_TAG_SIZE = 0.05
#: Side of the black square of the holder's tag (m).
HOLDER_TAG_SIZE = 0.04
#: Whiteboard half-extents (x depth, y width, z thickness) (m).
BOARD_HALF_SIZE = (0.18, 0.15, 0.005)
#: Marker holder block half-extents (x, y, z) (m).
HOLDER_HALF_SIZE = (0.035, 0.035, 0.035)
#: Height of the table top in the torso frame (m): table at 0.72 m, torso lift 0.25 m.
TABLE_TOP_Z = -0.320675
#: Board x offsets (m) of the three checkbox slots (rows of the form, nearest the robot first).
SLOT_X = (-0.11, 0.0, 0.11)
#: Board y offset (m) of the checkbox column (right of centre, so the tags fit on the left).
SLOT_Y = -0.045

# Tag centre in the object frame. Checkbox tags: black-square edge one inch from the box edge,
# on the +y side; marker frame x = -y_box (right, seen from the robot), y = +x_box, z = up.
_BOX_TAG_OFFSET_Y = CHECKBOX_SIDE / 2 + INCH + CHECKBOX_TAG_SIZE / 2
_BOX_TAG_QUAT = Rotation.from_euler("z", -90, degrees=True).as_quat()
# Holder tag on the front face (-x), centred; marker frame x = -y, y = +z, z = -x (towards the robot).
_HOLDER_TAG_QUAT = Rotation.from_matrix(np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])).as_quat()
#: Thickness (m) of a printed tag; a tag's pose is the centre of its outer face.
TAG_THICKNESS = 0.001
#: Pose ``(7,)`` of each object's tag (centre of its outer face) in that object's frame.
TAG_IN_OBJECT: dict[str, np.ndarray] = {
    **{f"{label}_box": np.array([0.0, _BOX_TAG_OFFSET_Y, TAG_THICKNESS, *_BOX_TAG_QUAT]) for label in CHECKBOX_LABELS},
    "marker_holder": np.array([-HOLDER_HALF_SIZE[0] - TAG_THICKNESS, 0.0, HOLDER_HALF_SIZE[2], *_HOLDER_TAG_QUAT]),
}
#: The tag table, the only place tag ids are written: each object's ArUco ``DICT_4X4_50`` id and the
#: side (m) of its tag's black square. The scene prints these tags; perception is given this table
#: (:attr:`WhiteboardSurvey.tags`) to find them.
TAGS: dict[str, dict[str, Any]] = {
    "robot_box": {"id": 0, "size": CHECKBOX_TAG_SIZE},
    "male_box": {"id": 1, "size": CHECKBOX_TAG_SIZE},
    "female_box": {"id": 2, "size": CHECKBOX_TAG_SIZE},
    "marker_holder": {"id": 3, "size": HOLDER_TAG_SIZE},
}


def yaw_pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """``(7,)`` pose at ``(x, y, z)`` (m) rotated by ``yaw`` (rad) about +z."""
    return np.array([x, y, z, *Rotation.from_euler("z", yaw).as_quat()])


def _check_pose(name: str, pose: Any) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{name} must be a finite (7,) pose (x, y, z, qx, qy, qz, qw), got {pose!r}")
    norm = np.linalg.norm(pose[3:])
    if abs(norm - 1.0) > 1e-6:
        raise ValueError(f"{name} quaternion must have unit norm, got norm {norm:.6g}")
    return pose


@dataclass
class TaskConfiguration:
    """One arrangement of the whiteboard, the three checkboxes and the marker holder.

    Attributes:
        name: identifier (e.g. ``"config_a"`` or ``"sampled_<seed>"``).
        board_pose: ``(7,)`` centre of the board's top surface, torso frame.
        checkbox_poses: ``(7,)`` centre of each checkbox square on the board surface, keyed by
            label ``"robot"``, ``"male"``, ``"female"``, torso frame.
        holder_pose: ``(7,)`` centre of the holder's base on the table, torso frame.
    """

    name: str
    board_pose: np.ndarray
    checkbox_poses: dict[str, np.ndarray]
    holder_pose: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.board_pose = _check_pose("board_pose", self.board_pose)
        self.holder_pose = _check_pose("holder_pose", self.holder_pose)
        if set(self.checkbox_poses) != set(CHECKBOX_LABELS):
            raise ValueError(f"checkbox_poses must have exactly the labels {CHECKBOX_LABELS}, got {sorted(self.checkbox_poses)}")
        self.checkbox_poses = {k: _check_pose(f"checkbox_poses[{k!r}]", self.checkbox_poses[k]) for k in CHECKBOX_LABELS}

    def object_pose(self, name: str) -> np.ndarray:
        """``(7,)`` geometry pose (box centre / holder base centre) of an object in :data:`OBJECT_NAMES`."""
        if name == "marker_holder":
            return self.holder_pose.copy()
        if name.endswith("_box") and name[: -len("_box")] in CHECKBOX_LABELS:
            return self.checkbox_poses[name[: -len("_box")]].copy()
        raise KeyError(f"unknown object {name!r}; expected one of {OBJECT_NAMES}")

    def tag_poses(self) -> dict[str, np.ndarray]:
        """``(7,)`` tag pose of every object in :data:`OBJECT_NAMES` (the poses perception reports)."""
        return {name: compose_poses(self.object_pose(name), TAG_IN_OBJECT[name]) for name in OBJECT_NAMES}

    def robot_slot(self) -> int:
        """Index (0 nearest the robot) of the form row holding the "robot" box."""
        local = relative_pose(self.board_pose, self.checkbox_poses["robot"])
        return int(np.argmin(np.abs(np.asarray(SLOT_X) - local[0])))


def _rectangle_corners(center_xy: np.ndarray, half: tuple[float, float]) -> np.ndarray:
    hx, hy = half
    return center_xy + np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def _footprints_in_board(config: TaskConfiguration) -> dict[str, np.ndarray]:
    """Axis-aligned (board-frame) rectangles ``(4, 2)`` of every box and every tag face."""
    rects: dict[str, np.ndarray] = {}
    face_half = CHECKBOX_TAG_SIZE * 0.75  # printed face = black square + quiet zone (2/3 rule)
    for label, pose in config.checkbox_poses.items():
        local = relative_pose(config.board_pose, pose)
        rects[f"{label}_box"] = _rectangle_corners(local[:2], (CHECKBOX_SIDE / 2, CHECKBOX_SIDE / 2))
        tag_local = relative_pose(config.board_pose, compose_poses(pose, TAG_IN_OBJECT[f"{label}_box"]))
        rects[f"{label}_tag"] = _rectangle_corners(tag_local[:2], (face_half, face_half))
    return rects


def validate_configuration(config: TaskConfiguration, *, min_gap: float = 0.005) -> list[str]:
    """Geometric validity problems of ``config`` (empty list = valid).

    Checks: the board is flat on the table; the checkboxes lie on the board surface, aligned
    with it, fully inside it (tags included) and apart from each other by ``min_gap`` (m);
    the holder stands on the table, off the board, and inside the left arm's work area.
    Reachability by IK is checked by the tests (it needs the robot model).
    """
    problems: list[str] = []
    board_rot = Rotation.from_quat(config.board_pose[3:])
    if abs(board_rot.apply([0, 0, 1])[2] - 1.0) > 1e-6:
        problems.append("board is not flat (its z axis must be vertical)")
    if abs(config.board_pose[2] - (TABLE_TOP_Z + 2 * BOARD_HALF_SIZE[2])) > 1e-6:
        problems.append(f"board surface z {config.board_pose[2]:.4f} is not table top + board thickness")
    for label, pose in config.checkbox_poses.items():
        local = relative_pose(config.board_pose, pose)
        if abs(local[2]) > 1e-6 or np.degrees(2 * np.arccos(min(1.0, abs(local[6])))) > 1e-4:
            problems.append(f"checkbox {label!r} is not on the board surface, aligned with it")
    rects = _footprints_in_board(config)
    hx, hy = BOARD_HALF_SIZE[0] - min_gap, BOARD_HALF_SIZE[1] - min_gap
    for name, r in rects.items():
        if np.any(np.abs(r[:, 0]) > hx) or np.any(np.abs(r[:, 1]) > hy):
            problems.append(f"{name} sticks out of the board")
    names = list(rects)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ra, rb = rects[a], rects[b]
            # Axis-aligned in the board frame: overlap iff the gap is negative on both axes.
            gap_x = max(ra[:, 0].min() - rb[:, 0].max(), rb[:, 0].min() - ra[:, 0].max())
            gap_y = max(ra[:, 1].min() - rb[:, 1].max(), rb[:, 1].min() - ra[:, 1].max())
            if max(gap_x, gap_y) < min_gap and a.split("_")[0] != b.split("_")[0]:
                problems.append(f"{a} and {b} overlap or are closer than {min_gap} m")
    if abs(config.holder_pose[2] - TABLE_TOP_Z) > 1e-6:
        problems.append("holder does not stand on the table")
    holder_in_board = relative_pose(config.board_pose, config.holder_pose)[:2]
    reach = max(HOLDER_HALF_SIZE[:2]) * np.sqrt(2) + min_gap
    if abs(holder_in_board[0]) < BOARD_HALF_SIZE[0] + reach and abs(holder_in_board[1]) < BOARD_HALF_SIZE[1] + reach:
        problems.append("holder stands on or too close to the board")
    for name, pose in (("board", config.board_pose), ("holder", config.holder_pose)):
        x, y = pose[:2]
        if not (WORK_AREA_X[0] <= x <= WORK_AREA_X[1] and WORK_AREA_Y[0] <= y <= WORK_AREA_Y[1]):
            problems.append(f"{name} at ({x:.3f}, {y:.3f}) is outside the left arm's work area x∈{WORK_AREA_X}, y∈{WORK_AREA_Y}")
    return problems


#: Work area of the left arm on the table (torso frame, m), checked by :func:`validate_configuration`.
WORK_AREA_X = (0.40, 0.80)
WORK_AREA_Y = (-0.10, 0.50)

# Ranges of the sampler (torso frame, m and rad).
_BOARD_X = (0.60, 0.68)
_BOARD_Y = (0.30, 0.36)
_BOARD_YAW = np.radians(10.0)
_BOX_JITTER = 0.008
_HOLDER_X = (0.48, 0.58)
_HOLDER_Y = (0.00, 0.07)
_HOLDER_YAW = np.radians(15.0)


def make_configuration(
    name: str,
    board_xy_yaw: tuple[float, float, float],
    slot_of_label: dict[str, int],
    holder_xy_yaw: tuple[float, float, float],
    box_offsets: dict[str, tuple[float, float]] | None = None,
) -> TaskConfiguration:
    """Build a configuration from board placement, form layout and holder placement.

    Args:
        name: configuration name.
        board_xy_yaw: board centre ``(x, y)`` (m, torso frame) and yaw (rad).
        slot_of_label: form row (0, 1, 2; 0 nearest the robot) of each checkbox label.
        holder_xy_yaw: holder base centre ``(x, y)`` (m) and yaw (rad).
        box_offsets: optional per-label ``(dx, dy)`` (m, board frame) shift from the slot.
    """
    if sorted(slot_of_label) != sorted(CHECKBOX_LABELS) or sorted(slot_of_label.values()) != [0, 1, 2]:
        raise ValueError(f"slot_of_label must map each of {CHECKBOX_LABELS} to a distinct slot 0..2, got {slot_of_label}")
    bx, by, byaw = board_xy_yaw
    board = yaw_pose(bx, by, TABLE_TOP_Z + 2 * BOARD_HALF_SIZE[2], byaw)
    box_offsets = box_offsets or {}
    boxes = {}
    for label in CHECKBOX_LABELS:
        dx, dy = box_offsets.get(label, (0.0, 0.0))
        local = np.array([SLOT_X[slot_of_label[label]] + dx, SLOT_Y + dy, 0.0, 0.0, 0.0, 0.0, 1.0])
        boxes[label] = compose_poses(board, local)
    hx, hy, hyaw = holder_xy_yaw
    return TaskConfiguration(name=name, board_pose=board, checkbox_poses=boxes, holder_pose=yaw_pose(hx, hy, TABLE_TOP_Z, hyaw))


def sample_configuration(seed_or_rng: int | np.random.Generator, name: str | None = None, max_tries: int = 100) -> TaskConfiguration:
    """A random valid configuration: board, form layout (which row is "robot") and holder.

    Args:
        seed_or_rng: an int seed or a numpy ``Generator`` (same seed, same configuration).
        name: configuration name; default ``"sampled_<seed>"`` (or ``"sampled"`` for a Generator).
        max_tries: rejection-sampling budget.
    """
    rng = np.random.default_rng(seed_or_rng)
    if name is None:
        name = f"sampled_{seed_or_rng}" if isinstance(seed_or_rng, (int, np.integer)) else "sampled"
    for _ in range(max_tries):
        board = (rng.uniform(*_BOARD_X), rng.uniform(*_BOARD_Y), rng.uniform(-_BOARD_YAW, _BOARD_YAW))
        slots = dict(zip(CHECKBOX_LABELS, (int(s) for s in rng.permutation(3))))
        offsets = {label: tuple(rng.uniform(-_BOX_JITTER, _BOX_JITTER, size=2)) for label in CHECKBOX_LABELS}
        holder = (rng.uniform(*_HOLDER_X), rng.uniform(*_HOLDER_Y), rng.uniform(-_HOLDER_YAW, _HOLDER_YAW))
        config = make_configuration(name, board, slots, holder, offsets)
        if not validate_configuration(config):
            return config
    raise RuntimeError(f"no valid configuration found in {max_tries} tries; the sampling ranges are inconsistent")


def named_configurations() -> dict[str, TaskConfiguration]:
    """The three fixed configurations the default demonstrations are recorded in.

    The "robot" box is in a different row of the form in each (nearest, middle, farthest), and
    the board and holder move between them.
    """
    rad = np.radians
    return {
        "config_a": make_configuration(
            "config_a", (0.62, 0.31, rad(-5.0)), {"robot": 0, "male": 1, "female": 2}, (0.52, 0.04, rad(0.0))
        ),
        "config_b": make_configuration(
            "config_b", (0.66, 0.34, rad(6.0)), {"male": 0, "robot": 1, "female": 2}, (0.56, 0.02, rad(10.0)),
            box_offsets={"robot": (0.005, -0.004), "male": (-0.004, 0.003)},
        ),
        "config_c": make_configuration(
            "config_c", (0.64, 0.32, rad(0.0)), {"female": 0, "male": 1, "robot": 2}, (0.50, 0.06, rad(-8.0)),
            box_offsets={"robot": (-0.006, 0.005), "female": (0.004, 0.0)},
        ),
    }


# --------------------------------------------------------------------------------------------
# Success check
# --------------------------------------------------------------------------------------------


def box_of_point(config: TaskConfiguration, point: np.ndarray, margin: float = 0.0) -> str | None:
    """Label of the checkbox whose square (shrunk by ``margin``) contains the board point ``(3,)``."""
    half = CHECKBOX_SIDE / 2 - margin
    for label, pose in config.checkbox_poses.items():
        local = transform_points(invert_pose(pose), point[None])[0]
        if abs(local[0]) <= half and abs(local[1]) <= half:
            return label
    return None


def _segments_cross(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> bool:
    """Do the 2-D segments p1–p2 and q1–q2 properly intersect."""

    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return orient(p1, p2, q1) * orient(p1, p2, q2) < 0 and orient(q1, q2, p1) * orient(q1, q2, p2) < 0


def _polylines_cross(a: np.ndarray, b: np.ndarray) -> bool:
    """Does any segment of polyline ``a`` ``(N, 2)`` cross any segment of ``b`` ``(M, 2)``."""
    # Thin both lines to ~2 mm spacing: the test is O(N·M) and contact points come every step.
    def thin(p):
        keep = [0]
        for i in range(1, len(p)):
            if np.linalg.norm(p[i] - p[keep[-1]]) >= 0.002:
                keep.append(i)
        if keep[-1] != len(p) - 1:
            keep.append(len(p) - 1)
        return p[keep]

    a, b = thin(a), thin(b)
    return any(_segments_cross(a[i], a[i + 1], b[j], b[j + 1]) for i in range(len(a) - 1) for j in range(len(b) - 1))


def extract_strokes(contact_steps: np.ndarray, max_gap_steps: int = 3) -> list[tuple[int, int]]:
    """Group the sorted step indices with pen–board contact into strokes.

    Args:
        contact_steps: ``(K,)`` increasing control-step indices at which the pen touched the board.
        max_gap_steps: a break of at most this many steps without contact does not end a stroke.
    Returns:
        ``(first, last)`` index pairs into ``contact_steps`` (inclusive) per stroke.
    """
    steps = np.asarray(contact_steps, dtype=np.int64)
    if steps.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(steps) > max_gap_steps + 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [steps.size - 1]])
    return list(zip(starts.tolist(), ends.tolist()))


#: The signals of :attr:`lfud.robot.ExecutionLog.signals` the success check reads (what a backend that
#: simulates the whiteboard survey reports, :class:`lfud.plugins.robots.mujoco_backend.MujocoBackend`):
#: ``pen_contact_steps`` ``(K,)`` int control steps with pen-tip–board contact, ``pen_contact_points``
#: ``(K, 3)`` the contact positions (m, torso frame), ``marker_attached`` ``(N,)`` bool the marker is held
#: by the gripper after each step, ``grasp_step`` int the first grasp (-1: none), ``release_steps`` list of
#: int, ``marker_lift_height`` float the marker's highest rise above its rest height (m).
SIGNALS: tuple[str, ...] = ("pen_contact_steps", "pen_contact_points", "marker_attached", "grasp_step", "release_steps",
                            "marker_lift_height")


def execution_signals(log: Any) -> dict[str, Any]:
    """The :data:`SIGNALS` of an :class:`lfud.robot.ExecutionLog`, as arrays and numbers.

    Raises:
        ValueError: ``log.signals`` lacks one (a backend that does not simulate the whiteboard survey).
    """
    signals = getattr(log, "signals", None)
    missing = [name for name in SIGNALS if not isinstance(signals, dict) or name not in signals]
    if missing:
        raise ValueError(f"the execution log's signals lack {missing} (has {sorted(signals or {})}): the whiteboard survey is "
                       "judged from the pen contacts and the marker a backend that simulates it reports (robot=mujoco)")
    return {
        "pen_contact_steps": np.asarray(signals["pen_contact_steps"], dtype=np.int64).reshape(-1),
        "pen_contact_points": np.asarray(signals["pen_contact_points"], dtype=np.float64).reshape(-1, 3),
        "marker_attached": np.asarray(signals["marker_attached"], dtype=bool).reshape(-1),
        "grasp_step": int(signals["grasp_step"]),
        "release_steps": [int(k) for k in signals["release_steps"]],
        "marker_lift_height": float(signals["marker_lift_height"]),
    }


def check_success(log: Any, config: TaskConfiguration, *, min_stroke_length: float = 0.015) -> SuccessReport:
    """Did the execution in ``log`` draw an X in the "robot" box after picking up the marker?

    Judged from what the simulation recorded (``log`` is an :class:`lfud.robot.ExecutionLog`, its
    :data:`SIGNALS` in ``log.signals``), never from the plan. Conditions, checked in this order:

    1. the marker was grasped (``grasp_step >= 0``) and lifted out of its holder (0.05 m);
    2. the pen touched the board only after the grasp, while held;
    3. no pen contact point lies inside the "male" or "female" box;
    4. at least two strokes of length >= ``min_stroke_length`` (m) lie entirely inside the
       "robot" box, and two of them cross each other (an X, not two parallel lines).

    A stroke is a run of control steps with pen–board contact (gaps of up to 3 steps bridged);
    its points are the recorded contact positions (torso frame).
    """
    signals = execution_signals(log)
    grasp_step, lift = signals["grasp_step"], signals["marker_lift_height"]
    details: dict[str, Any] = {"grasp_step": grasp_step, "lift_height": lift}
    contact_steps = signals["pen_contact_steps"]
    points = signals["pen_contact_points"]
    details["num_contacts"] = int(contact_steps.size)
    if grasp_step < 0:
        return SuccessReport(False, "the marker was never grasped", details)
    if lift < 0.05:
        return SuccessReport(False, f"the marker was lifted only {lift:.3f} m out of its holder (< 0.05 m)", details)
    if contact_steps.size == 0:
        return SuccessReport(False, "the pen never touched the board", details)
    details["first_contact_step"] = int(contact_steps[0])
    if contact_steps[0] < grasp_step:
        return SuccessReport(False, "the pen touched the board before the marker was picked up", details)
    held = signals["marker_attached"]
    if not np.all(held[contact_steps]):
        return SuccessReport(False, "the pen touched the board while not held by the gripper", details)
    labels = [box_of_point(config, p) for p in points]
    details["contacts_per_box"] = {lab: int(sum(l == lab for l in labels)) for lab in (*CHECKBOX_LABELS, None)}
    for other in ("male", "female"):
        if details["contacts_per_box"][other] > 0:
            return SuccessReport(False, f"ink in the {other!r} box ({details['contacts_per_box'][other]} contact points)", details)
    strokes = []
    board_from_torso = invert_pose(config.board_pose)
    for first, last in extract_strokes(contact_steps):
        pts = points[first : last + 1]
        length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        inside = {box_of_point(config, p) for p in pts}
        strokes.append(
            {
                "start_step": int(contact_steps[first]),
                "end_step": int(contact_steps[last]),
                "length": length,
                "box": inside.pop() if len(inside) == 1 else None,
                "points_board_xy": transform_points(board_from_torso, pts)[:, :2],
            }
        )
    details["strokes"] = [{k: v for k, v in s.items() if k != "points_board_xy"} for s in strokes]
    in_robot = [s for s in strokes if s["box"] == "robot" and s["length"] >= min_stroke_length]
    if len(in_robot) < 2:
        return SuccessReport(
            False, f"{len(in_robot)} stroke(s) of >= {min_stroke_length} m entirely inside the 'robot' box (need 2)", details
        )
    for i, a in enumerate(in_robot):
        for b in in_robot[i + 1 :]:
            if _polylines_cross(a["points_board_xy"], b["points_board_xy"]):
                return SuccessReport(True, "the marker was picked up and an X was drawn inside the 'robot' box", details)
    return SuccessReport(False, "strokes inside the 'robot' box do not cross (no X)", details)


# --------------------------------------------------------------------------------------------
# The task plugin
# --------------------------------------------------------------------------------------------

#: Colours (RGB) of what :meth:`WhiteboardSurvey.scene_geometry` draws.
_ROBOT_BOX_COLOR = (0, 170, 0)
_OTHER_BOX_COLOR = (120, 120, 120)
_CONTACT_IN_ROBOT_BOX = (0, 170, 0)
_CONTACT_OUTSIDE = (220, 0, 0)
_CONTACT_UNKNOWN = (255, 140, 0)


class WhiteboardSurvey:
    """The whiteboard survey as a task plugin (:class:`lfud.task.Task`; ``conf/task/whiteboard_survey.yaml``).

    Performed by the PR2 in the MuJoCo scene of :mod:`lfud.plugins.tasks.whiteboard_survey.scene`
    (``robot=mujoco``); judged by :func:`check_success` from the signals that backend reports.

    Args:
        name: the task's name, ``"whiteboard_survey"`` (the only one: the option is there so that every task's
            config has a ``name``, e.g. for a dataset's repository id; ``task=metaworld task.name=...`` chooses
            a MetaWorld task).
        min_stroke_length: shortest stroke (m) inside the "robot" box that counts towards the X.
        demonstrator: settings of the scripted demonstrator
            (:class:`lfud.plugins.tasks.whiteboard_survey.demonstrator.ScriptedDemonstrator`'s constructor
            arguments, e.g. ``{"time_scale": 0.8}``); ``None``: its defaults.
    """

    name = "whiteboard_survey"
    description = TASK_DESCRIPTION

    def __init__(self, name: str = "whiteboard_survey", min_stroke_length: float = 0.015,
                 demonstrator: dict[str, Any] | None = None) -> None:
        if name != WhiteboardSurvey.name:
            from lfud.errors import ConfigError

            raise ConfigError(f"task.name of the whiteboard survey is {WhiteboardSurvey.name!r}, got {name!r} "
                              "(another task is chosen by task=..., e.g. task=metaworld task.name=pick-place-v3)")
        self.name = name
        self.min_stroke_length = min_stroke_length
        self.demonstrator = demonstrator
        self._demonstrator: Any = None
        self._demonstrator_settings: dict[str, Any] | None = None

    @property
    def object_names(self) -> tuple[str, ...]:
        """:data:`OBJECT_NAMES`: the three checkboxes and the marker holder (their tags' poses are the frames)."""
        return OBJECT_NAMES

    @property
    def tags(self) -> dict[str, dict[str, Any]]:
        """The tag table :data:`TAGS` (a copy): object name -> ``{"id": ArUco DICT_4X4_50 id, "size": black square's side (m)}``."""
        return {name: dict(row) for name, row in TAGS.items()}

    # ------------------------------------------------------------------ configurations
    def sample_configuration(self, seed: int) -> TaskConfiguration:
        """:func:`sample_configuration` of ``seed`` (named ``"sampled_<seed>"``)."""
        return sample_configuration(int(seed))

    def named_configurations(self) -> dict[str, TaskConfiguration]:
        """:func:`named_configurations`: the three configurations the paper's demonstrations are recorded in."""
        return named_configurations()

    # ------------------------------------------------------------------ judging
    def check_success(self, log: Any, config: TaskConfiguration) -> SuccessReport:
        """:func:`check_success` with this task's ``min_stroke_length``."""
        if not isinstance(config, TaskConfiguration):
            raise TypeError(f"the whiteboard survey judges a whiteboard TaskConfiguration, got {type(config).__name__}")
        return check_success(log, config, min_stroke_length=self.min_stroke_length)

    def execution_summary(self, log: Any) -> dict[str, Any]:
        """``grasp_step`` (-1: never), ``releases`` (count), ``contacts`` (pen–board contact steps) and
        ``lift_height`` (m) of an execution, from its :data:`SIGNALS`."""
        signals = execution_signals(log)
        return {"grasp_step": signals["grasp_step"], "releases": len(signals["release_steps"]),
                "contacts": int(signals["pen_contact_steps"].size), "lift_height": signals["marker_lift_height"]}

    # ------------------------------------------------------------------ demonstrations
    def demonstration_plan(self, seed: int) -> list[DemonstrationRequest]:
        """The seven demonstrations of Niekum (2013) for ``seed``
        (:func:`lfud.plugins.tasks.whiteboard_survey.demonstrator.default_demonstration_plan`)."""
        from lfud.plugins.tasks.whiteboard_survey.demonstrator import default_demonstration_plan

        return default_demonstration_plan(int(seed))

    def demonstrate(self, backend: Any, request: DemonstrationRequest) -> Any:
        """Record ``request`` on ``backend`` with the scripted demonstrator; the
        :class:`lfud.demonstration.Demonstration` (its object poses the simulator's, at the start).

        ``request.options``: ``twitch`` (bool, begin with the teacher's shoulder twitch) and ``variant``
        (``"draw"``, the task, or ``"lift_overhead"``: pick the marker up and lift it above the head).

        Raises:
            DemonstrationFailed: a ``"draw"`` demonstration failed the success check, or a ``"lift_overhead"``
                one did not pick the marker up (lift it 0.05 m).
        """
        from lfud.task import DemonstrationFailed

        options = dict(request.options)
        unknown = sorted(set(options) - {"twitch", "variant"})
        if unknown:
            raise ValueError(f"demonstration options {unknown} are not whiteboard-survey options; expected twitch, variant")
        demonstrator = self.scripted_demonstrator()
        demo = demonstrator.demonstrate(backend, request.config, request.seed, **options)
        log = demonstrator.last_log_
        if options.get("variant", "draw") == "draw":
            report = self.check_success(log, request.config)
            if not report.success:
                raise DemonstrationFailed(f"demonstration in {request.config.name} (seed {request.seed}) failed: {report.reason}")
        else:
            signals = execution_signals(log)
            if signals["grasp_step"] < 0 or signals["marker_lift_height"] < 0.05:
                raise DemonstrationFailed(f"demonstration in {request.config.name} (seed {request.seed}, {options['variant']}) "
                                          f"did not pick the marker up (lifted {signals['marker_lift_height']:.3f} m)")
        return demo

    def scripted_demonstrator(self) -> Any:
        """The :class:`~lfud.plugins.tasks.whiteboard_survey.demonstrator.ScriptedDemonstrator` with the
        :attr:`demonstrator` settings (built on first use, again after the settings change).

        Raises:
            ConfigError: a setting it does not have (named ``task.demonstrator.<name>``, with the closest
                one), or of the wrong type.
        """
        from lfud.errors import ConfigError, check_option_types
        from lfud.plugins.tasks.whiteboard_survey.demonstrator import ScriptedDemonstrator

        settings = dict(self.demonstrator or {})
        if self._demonstrator is None or settings != self._demonstrator_settings:
            if self.demonstrator is not None and not isinstance(self.demonstrator, Mapping):
                raise ConfigError(f"task.demonstrator must be a mapping of ScriptedDemonstrator settings, got {self.demonstrator!r}")
            check_option_types(ScriptedDemonstrator, settings, "task.demonstrator")
            self._demonstrator, self._demonstrator_settings = ScriptedDemonstrator(**settings), settings
        return self._demonstrator

    # ------------------------------------------------------------------ drawing
    def scene_geometry(self, config: TaskConfiguration | None, log: Any = None) -> list[Any]:
        """What a visualiser draws of this task (:class:`lfud.viz.Drawing`, torso frame).

        ``checkboxes``: the outline of each checkbox of ``config``, the "robot" box green; with an execution
        ``log``, ``contacts``: its pen–board contact points, green inside the "robot" box, red outside
        (orange without a ``config``).
        """
        from lfud.viz import Drawing

        drawings = []
        if config is not None:
            h = CHECKBOX_SIDE / 2
            square = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0], [-h, -h, 0.0]])
            labels = list(config.checkbox_poses)
            drawings.append(Drawing("checkboxes", "lines", [transform_points(config.checkbox_poses[b], square) for b in labels],
                                    colors=np.array([_ROBOT_BOX_COLOR if b == "robot" else _OTHER_BOX_COLOR for b in labels], np.uint8),
                                    labels=labels))
        if log is not None:
            contacts = execution_signals(log)["pen_contact_points"]
            if config is None:
                colors = np.tile(np.array(_CONTACT_UNKNOWN, np.uint8), (len(contacts), 1))
            else:
                inside = np.array([box_of_point(config, p) == "robot" for p in contacts], dtype=bool).reshape(-1, 1)
                colors = np.where(inside, np.array(_CONTACT_IN_ROBOT_BOX, np.uint8), np.array(_CONTACT_OUTSIDE, np.uint8)).astype(np.uint8)
            drawings.append(Drawing("contacts", "points", contacts, colors=colors, radius=2.0))
        return drawings
