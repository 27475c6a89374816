"""Scripted demonstrator: natural, unsegmented whiteboard-survey demonstrations in simulation.

A demonstration is planned as a Cartesian path of the left tool frame (position + orientation)
and a gripper opening, phase by phase, with the variability a person shows: segment durations
scaled by ``U(0.8, 1.25)``, via points jittered, pauses and hesitations of random length, X size
and stroke angles varied, a low-frequency hand tremor (white noise through a 2 Hz first-order
low-pass; off while the pen is on the board), optionally the teacher's first-contact shoulder
twitch, and the "lift over the head" variant. The path is turned into joints by the project's IK
(:class:`lfud.kinematics.ArmKinematics` of the backend's robot description, damped least squares),
warm-started at every 100 Hz step, then executed on the backend; the **measured** joints and
gripper are what is recorded (as in kinesthetic teaching), the commanded ones become the
demonstration's ``action``. The demonstrator drives the backend through
:class:`lfud.robot.RobotBackend` only; its plan (the pen-down grasp, the overhead pose) is the PR2's.

Ground-truth phases (:data:`PHASE_NAMES`) are kept per step for evaluation only.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lfud.demonstration import Demonstration
from lfud.geometry import transform_points
from lfud.kinematics import ArmKinematics
from lfud.plugins.tasks.whiteboard_survey.scene import MARKER_GRASP_BELOW_TOP, MARKER_LENGTH, marker_grasp_point_in_holder
from lfud.plugins.tasks.whiteboard_survey.task import TASK_DESCRIPTION, TaskConfiguration, named_configurations
from lfud.robot import RobotDescription
from lfud.task import DemonstrationRequest

#: Phase labels, in the index order used by ``Demonstration.true_phase``.
PHASE_NAMES: tuple[str, ...] = ("twitch", "reach", "grasp", "lift", "move_to_box", "draw", "retract", "lift_overhead")
_PHASE = {name: i for i, name in enumerate(PHASE_NAMES)}

#: Tool orientation for every grasp and stroke: approach axis (tool x) straight down, fingers
#: opening along the torso x axis. (Quaternion x y z w, torso frame.)
PEN_DOWN_QUAT = Rotation.from_matrix(np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])).as_quat()


#: Arm joints (rad) of the "lift over the head" pose (roll joints are kept from the grasp).
OVERHEAD_JOINTS = np.array([0.75, -0.45, 0.2, -1.25, 0.0, -0.3, 0.0])


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk time scaling ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` in ``[0, 1]``."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def default_demonstration_plan(seed: int = 0) -> list[DemonstrationRequest]:
    """The seven demonstrations of Niekum (2013): two in each of the three named configurations,
    one "lift over the head" variant, three beginning with the shoulder twitch.

    Each :class:`lfud.task.DemonstrationRequest` has the named configuration, the seed ``1000 · seed + i``
    and the options ``twitch`` (begin with the teacher's shoulder twitch) and ``variant`` (``"draw"``, the
    task, or ``"lift_overhead"``: pick the marker up and lift it above the head).
    """
    configs = named_configurations()
    names = ("config_a", "config_a", "config_b", "config_b", "config_c", "config_c", "config_b")
    variants = ("draw",) * 6 + ("lift_overhead",)
    twitches = (True, False, False, True, False, True, False)
    return [DemonstrationRequest(configs[c], seed * 1000 + i, {"twitch": t, "variant": v})
            for i, (c, v, t) in enumerate(zip(names, variants, twitches))]


@dataclass
class CartesianPlan:
    """A planned demonstration before IK.

    Attributes:
        positions: ``(T, 3)`` tool-frame positions (m, torso frame).
        quats: ``(T, 4)`` tool orientations (x y z w).
        gripper: ``(T,)`` commanded opening in ``[0, 1]``.
        phase: ``(T,)`` int phase index into :data:`PHASE_NAMES`.
        joint_offsets: ``(T, J)`` joint-space additions (rad) after IK (the twitch), zeros elsewhere.
    """

    positions: np.ndarray
    quats: np.ndarray
    gripper: np.ndarray
    phase: np.ndarray
    joint_offsets: np.ndarray
    info: dict = field(default_factory=dict)


class _PlanBuilder:
    """Appends segments of a Cartesian plan at a fixed rate."""

    def __init__(self, rate_hz: float, start_pos: np.ndarray, start_quat: np.ndarray, gripper: float) -> None:
        self.rate = rate_hz
        self.pos = [np.asarray(start_pos, float)]
        self.quat = [np.asarray(start_quat, float)]
        self.grip = [float(gripper)]
        self.phase = [_PHASE["reach"]]
        self.tremor_on = [True]

    def _steps(self, duration: float) -> int:
        return max(1, int(round(duration * self.rate)))

    def move(self, target, duration: float, phase: str, *, quat=None, gripper: float | None = None, tremor: bool = True) -> None:
        """Minimum-jerk straight line (and slerp) from the current pose to ``target``."""
        n = self._steps(duration)
        p0, q0, g0 = self.pos[-1], self.quat[-1], self.grip[-1]
        q1 = q0 if quat is None else np.asarray(quat, float)
        g1 = g0 if gripper is None else float(gripper)
        s = minimum_jerk(np.arange(1, n + 1) / n)
        slerp = Slerp([0.0, 1.0], Rotation.from_quat([q0, q1]))
        rots = slerp(s).as_quat()
        for i in range(n):
            self.pos.append(p0 + (np.asarray(target, float) - p0) * s[i])
            self.quat.append(rots[i])
            self.grip.append(g0 + (g1 - g0) * s[i])
            self.phase.append(_PHASE[phase])
            self.tremor_on.append(tremor)

    def hold(self, duration: float, phase: str, *, gripper: float | None = None, tremor: bool = True) -> None:
        self.move(self.pos[-1], duration, phase, gripper=gripper, tremor=tremor)

    def build(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        if len(self.phase) > 1:
            self.phase[0] = self.phase[1]  # the start sample belongs to the first segment
        return (np.array(self.pos), np.array(self.quat), np.array(self.grip), np.array(self.phase), np.array(self.tremor_on))


@functools.cache
def _arm_kinematics(robot: RobotDescription, damping: float, iterations: int, tolerance: float) -> ArmKinematics:
    """The demonstrator's :class:`~lfud.kinematics.ArmKinematics` of ``robot`` (one per robot and settings):
    constant damping ``damping`` (λ², no error-dependent part), ``iterations`` per waypoint, position and
    rotation tolerance ``tolerance`` (m, rad)."""
    return ArmKinematics(robot, pos_tolerance=tolerance, rot_tolerance=tolerance, max_iterations=iterations,
                         damping=damping, error_damping=0.0)


class ScriptedDemonstrator:
    """Plans and records whiteboard-survey demonstrations with human-like variability.

    Args:
        time_scale: multiplies every duration (1.0 ≈ 12–16 s per demonstration; < 1 is faster,
            e.g. for tests).
        duration_jitter: range of the per-segment duration factor.
        via_point_noise: std (m) of via-point jitter.
        tremor_amplitude: std (m) of the hand tremor.
        tremor_cutoff_hz: cut-off of the tremor's first-order low-pass.
        x_half_length: nominal half-length (m) of each X stroke.
        x_size_range: range of the X size factor.
        x_angle_std_deg: std of each stroke's angle about its nominal ±45°.
        x_center_std: std (m) of the X centre from the box centre.
        pen_press_depth: planned depth (m) of the pen tip below the board surface while drawing
            (the arm really presses; the board stops the pen).
        twitch_amplitude: shoulder pan/lift bump (rad) of the twitch.
        ik_damping: damping λ (m/rad) of the damped-least-squares IK (:class:`lfud.kinematics.ArmKinematics`
            with ``damping = λ²`` and no error-dependent part).
        ik_iterations: IK iterations per waypoint at most.
        ik_tolerance: IK position (m) and rotation (rad) tolerance.
    """

    def __init__(
        self,
        time_scale: float = 1.0,
        duration_jitter: tuple[float, float] = (0.8, 1.25),
        via_point_noise: float = 0.01,
        tremor_amplitude: float = 0.0008,
        tremor_cutoff_hz: float = 2.0,
        x_half_length: float = 0.022,
        x_size_range: tuple[float, float] = (0.8, 1.1),
        x_angle_std_deg: float = 8.0,
        x_center_std: float = 0.003,
        pen_press_depth: float = 0.001,
        twitch_amplitude: float = 0.06,
        ik_damping: float = 1e-3,
        ik_iterations: int = 30,
        ik_tolerance: float = 1e-5,
    ) -> None:
        self.time_scale = time_scale
        self.duration_jitter = duration_jitter
        self.via_point_noise = via_point_noise
        self.tremor_amplitude = tremor_amplitude
        self.tremor_cutoff_hz = tremor_cutoff_hz
        self.x_half_length = x_half_length
        self.x_size_range = x_size_range
        self.x_angle_std_deg = x_angle_std_deg
        self.x_center_std = x_center_std
        self.pen_press_depth = pen_press_depth
        self.twitch_amplitude = twitch_amplitude
        self.ik_damping = ik_damping
        self.ik_iterations = ik_iterations
        self.ik_tolerance = ik_tolerance

    def kinematics(self, robot: RobotDescription) -> ArmKinematics:
        """The :class:`~lfud.kinematics.ArmKinematics` of ``robot`` with this demonstrator's IK settings (shared)."""
        return _arm_kinematics(robot, float(self.ik_damping) ** 2, int(self.ik_iterations), float(self.ik_tolerance))

    # ------------------------------------------------------------------ planning
    def plan(self, backend, config: TaskConfiguration, rng: np.random.Generator, *, twitch: bool = False,
             variant: str = "draw") -> CartesianPlan:
        """The Cartesian plan of one demonstration from the backend's current (start) state.

        Uses the backend's ground truth (marker grasp point, tool-to-tip length) as a person
        would use their eyes; ``config`` gives the box to draw in.
        """
        if variant not in ("draw", "lift_overhead"):
            raise ValueError(f"variant must be 'draw' or 'lift_overhead', got {variant!r}")
        rate = backend.control_rate_hz

        def dur(nominal: float) -> float:
            return nominal * self.time_scale * rng.uniform(*self.duration_jitter)

        def jitter(n: int = 3) -> np.ndarray:
            return rng.normal(0.0, self.via_point_noise, size=n)

        start = backend.tool_pose()
        b = _PlanBuilder(rate, start[:3], start[3:], gripper=1.0)

        twitch_steps = 0
        if twitch:
            twitch_steps = int(round(dur(0.8) * rate))
            b.hold(twitch_steps / rate, "twitch")
        b.hold(dur(0.5), "reach")
        grasp = transform_points(config.holder_pose, marker_grasp_point_in_holder()[None])[0]
        above = grasp + np.array([0.0, 0.0, 0.10])
        b.move(above + jitter(), dur(2.4), "reach", quat=PEN_DOWN_QUAT)
        b.move(above + 0.3 * jitter(), dur(0.6), "reach")
        b.move(grasp, dur(1.2), "reach", tremor=False)
        b.hold(dur(0.3), "grasp", tremor=False)
        b.hold(dur(0.6), "grasp", gripper=0.0, tremor=False)
        b.hold(dur(0.4), "grasp", tremor=False)
        b.move(grasp + np.array([0.0, 0.0, 0.15]), dur(1.3), "lift")
        info: dict = {"grasp_point": grasp}
        if variant == "lift_overhead":
            # Above the head the pen-down orientation is out of reach (shoulder lift >= -0.52 rad),
            # so this move is planned in joint space: shoulder up, elbow bent, hand raised. The
            # Cartesian samples here are placeholders, replaced by FK in joint_trajectory.
            start = len(b.pos)
            n_move, n_hold = int(round(dur(2.8) * rate)), int(round(dur(1.5) * rate))
            b.hold((n_move + n_hold) / rate, "lift_overhead")
            goal = OVERHEAD_JOINTS + rng.normal(0.0, 0.05, 7) * np.array([1, 0, 1, 1, 0, 1, 0])
            info["joint_move"] = (start, goal, n_move)
        else:
            tip_below_tool = MARKER_LENGTH - MARKER_GRASP_BELOW_TOP  # pen tip is this far along tool x (down)
            strokes = self._x_strokes(config, rng)
            info["strokes"] = strokes
            down = np.array([0.0, 0.0, tip_below_tool])
            surface_z = config.board_pose[2]
            hover = 0.03
            first = strokes[0][0]
            b.move(np.array([first[0], first[1], surface_z + hover]) + down + np.append(0.3 * jitter(2), 0.0), dur(2.0), "move_to_box")
            for i, (p0, p1) in enumerate(strokes):
                b.move(np.array([p0[0], p0[1], surface_z + 0.01]) + down, dur(0.5), "draw")
                b.hold(dur(0.2) * rng.uniform(0.3, 1.5), "draw")  # hesitation before contact
                b.move(np.array([p0[0], p0[1], surface_z - self.pen_press_depth]) + down, dur(0.35), "draw", tremor=False)
                b.move(np.array([p1[0], p1[1], surface_z - self.pen_press_depth]) + down, dur(0.8), "draw", tremor=False)
                b.move(np.array([p1[0], p1[1], surface_z + (0.015 if i == 0 else 0.03)]) + down, dur(0.35), "draw")
            # Up off the board, then back and to the left, clearing the camera's view of the form.
            b.move(b.pos[-1] + np.array([-0.02, 0.01, 0.07]) + 0.3 * jitter(), dur(0.8), "retract")
            b.move(b.pos[-1] + np.array([-0.12, 0.14, 0.05]) + jitter(), dur(1.4), "retract")
            b.hold(dur(0.6), "retract")
        pos, quat, grip, phase, tremor_on = b.build()
        pos = pos + self._tremor(len(pos), rate, rng) * tremor_on[:, None]
        offsets = np.zeros((len(pos), backend.description.num_joints))
        if twitch:
            # A raised-cosine bump of the shoulder (the teacher grabbing the arm), back to rest.
            n = twitch_steps
            bump = 0.5 * (1 - np.cos(2 * np.pi * np.arange(1, n + 1) / n))
            signs = rng.choice([-1.0, 1.0], size=2)
            offsets[1 : n + 1, 0] = signs[0] * self.twitch_amplitude * rng.uniform(0.6, 1.0) * bump
            offsets[1 : n + 1, 1] = signs[1] * self.twitch_amplitude * rng.uniform(0.6, 1.0) * bump
        return CartesianPlan(pos, quat, grip, phase, offsets, info)

    def _x_strokes(self, config: TaskConfiguration, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
        """Two ``(start, end)`` pen-tip xy points ``(2,)`` (torso frame) crossing in the robot box."""
        box = config.checkbox_poses["robot"]
        yaw = Rotation.from_quat(box[3:]).as_euler("xyz")[2]
        centre = transform_points(box, np.array([[*rng.normal(0.0, self.x_center_std, 2), 0.0]]))[0, :2]
        half = self.x_half_length * rng.uniform(*self.x_size_range)
        strokes = []
        # Stroke 1 runs from far-left to near-right as seen by the robot, stroke 2 from far-right to near-left.
        for nominal in (np.radians(-135.0 + 180.0), np.radians(-45.0 + 180.0)):
            angle = yaw + nominal + np.radians(rng.normal(0.0, self.x_angle_std_deg))
            u = np.array([np.cos(angle), np.sin(angle)])
            h = half * rng.uniform(0.9, 1.1)
            strokes.append((centre + h * u, centre - h * u))
        return strokes

    def _tremor(self, n: int, rate: float, rng: np.random.Generator) -> np.ndarray:
        """``(n, 3)`` band-limited tremor (m): white noise through a first-order low-pass, scaled to
        :attr:`tremor_amplitude` std."""
        if self.tremor_amplitude <= 0:
            return np.zeros((n, 3))
        alpha = 1.0 - np.exp(-2 * np.pi * self.tremor_cutoff_hz / rate)
        white = rng.normal(size=(n, 3))
        out = np.zeros((n, 3))
        for i in range(1, n):
            out[i] = out[i - 1] + alpha * (white[i] - out[i - 1])
        # Stationary std of the filter output is sqrt(alpha / (2 - alpha)).
        return out * self.tremor_amplitude / np.sqrt(alpha / (2 - alpha))

    # ------------------------------------------------------------------ IK + execution
    def joint_trajectory(self, backend, plan: CartesianPlan) -> tuple[np.ndarray, dict]:
        """``(T, J + 1)`` commanded joints + gripper for ``plan``: IK of :meth:`kinematics` along the path, each
        waypoint seeded with the previous one's solution, from the backend's measured joints.

        Returns the commands and ``{"ik_max_position_error": m, "ik_max_rotation_error": rad,
        "ik_unconverged": waypoints}``; the samples of a joint-space move (``plan.info["joint_move"]``) get
        their tool poses by forward kinematics.
        """
        kinematics = self.kinematics(backend.description)
        j = kinematics.num_joints
        q, _ = backend.joint_state()
        n = len(plan.positions)
        out = np.zeros((n, j + 1))
        joint_move = plan.info.get("joint_move")
        cartesian_end = joint_move[0] if joint_move else n
        path = kinematics.inverse_path(np.column_stack([plan.positions[:cartesian_end], plan.quats[:cartesian_end]]), q)
        out[:cartesian_end, :j] = path.q
        if joint_move:
            start, goal, n_move = joint_move
            q = path.q[-1] if cartesian_end else q
            # Keep the roll joints (continuous) where they are; move the others by minimum jerk.
            goal = np.where(kinematics.continuous_joints, q, goal)
            s = minimum_jerk(np.arange(1, n - start + 1) / n_move)
            out[start:, :j] = q + s[:, None] * (goal - q)
            fk = kinematics.forward(out[start:, :j])
            plan.positions[start:], plan.quats[start:] = fk[:, :3], fk[:, 3:]
        out[:, :j] += plan.joint_offsets
        out[:, j] = plan.gripper
        info = {"ik_max_position_error": float(path.position_error.max(initial=0.0)),
                "ik_max_rotation_error": float(path.rotation_error.max(initial=0.0)),
                "ik_unconverged": int(np.count_nonzero(~path.converged))}
        return out, info

    def demonstrate(self, backend, config: TaskConfiguration, seed: int | np.random.Generator, *, twitch: bool = False,
                    variant: str = "draw") -> Demonstration:
        """Reset ``backend`` to ``config``, plan, execute and record one demonstration.

        The execution log, the plan and the IK figures stay in :attr:`last_log_`, :attr:`last_plan_` and
        :attr:`last_ik_info_`.
        """
        if not isinstance(config, TaskConfiguration):
            raise TypeError(f"the whiteboard-survey demonstrator demonstrates in a whiteboard TaskConfiguration, got {type(config).__name__}")
        rng = np.random.default_rng(seed)
        backend.reset(config)
        poses = backend.object_poses()
        camera = backend.camera_frame().as_dict()
        plan = self.plan(backend, config, rng, twitch=twitch, variant=variant)
        commanded, ik_info = self.joint_trajectory(backend, plan)
        log = backend.execute(commanded)
        demo = Demonstration(
            joint_positions=log.joint_positions,
            gripper=log.gripper,
            fps=backend.control_rate_hz,
            object_poses=poses,
            ee_pose=log.tool_poses,
            action=commanded,
            task=TASK_DESCRIPTION,
            config_name=config.name,
            true_phase=plan.phase,
            phase_names=list(PHASE_NAMES),
            true_object_poses={k: v.copy() for k, v in poses.items()},
            camera=camera,
            robot=backend.description.name,
            joint_names=backend.description.joint_names,
            action_names=tuple(backend.action_features["action"]["names"]),
        )
        self.last_log_ = log
        self.last_plan_ = plan
        self.last_ik_info_ = ik_info
        return demo
