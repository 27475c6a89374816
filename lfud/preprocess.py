"""Demonstrations to the series the segmenters consume (Niekum 2013 preprocessing, bparhmm.md §3).

Per demonstration: tool pose by forward kinematics of the arm joints (one source of truth),
quaternion signs made continuous, resampled to ``rate_hz`` (linear interpolation for position
and gripper, slerp for the orientation), moving-average smoothing, giving the 8-D series
``(x, y, z, qx, qy, qz, qw, gripper)``. Over all demonstrations together: centring by the mean
of the concatenated series and scaling each dimension by the standard deviation of its first
differences, so a step of the normalised series has unit variance.

Units: positions in metres, quaternions scalar-last, gripper opening in ``[0, 1]``, time in s.
"""

from __future__ import annotations

import copy

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lfud.demonstration import Demonstration, first_non_finite
from lfud.errors import ConfigError, InputError
from lfud.geometry import make_quaternions_continuous, normalize_quaternions

#: Names of the preprocessed dimensions (the first seven without the gripper).
DIMENSION_NAMES: tuple[str, ...] = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
_QUAT = slice(3, 7)


def resample_times(duration: float, rate_hz: float) -> np.ndarray:
    """``(T',)`` times ``0, 1/rate_hz, ...`` up to and including ``duration`` (s)."""
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    if duration < 0:
        raise ValueError(f"duration must be >= 0, got {duration}")
    # The small slack keeps the last sample when duration * rate_hz is an integer up to rounding.
    count = int(np.floor(duration * rate_hz + 1e-9)) + 1
    return np.arange(count) / rate_hz


def resample_linear(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``(T, D)`` ``values`` sampled at ``(T,)`` ``times`` onto ``(T',)`` ``new_times``."""
    times, values = _check_series(times, values)
    return np.column_stack([np.interp(new_times, times, values[:, d]) for d in range(values.shape[1])])


def resample_quaternions(times: np.ndarray, quaternions: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Slerp of ``(T, 4)`` xyzw quaternions onto ``new_times``; ``(T', 4)`` unit, sign-continuous.

    The output's first sample takes the sign of the input's first sample.
    """
    times, quaternions = _check_series(times, quaternions)
    if quaternions.shape[1] != 4:
        raise ValueError(f"quaternions must have shape (T, 4), got {quaternions.shape}")
    if times.shape[0] == 1:
        out = np.repeat(normalize_quaternions(quaternions), len(new_times), axis=0)
    else:
        out = Slerp(times, Rotation.from_quat(quaternions))(new_times).as_quat()
    if out.shape[0] and np.dot(out[0], quaternions[0]) < 0:
        out = -out
    return make_quaternions_continuous(out)


def moving_average(values: np.ndarray, radius: int) -> np.ndarray:
    """Centred moving average of ``(T, D)`` values over ``2 * radius + 1`` samples.

    Near the ends the window is truncated to the samples that exist (sample ``k`` averages
    ``max(0, k - radius) … min(T - 1, k + radius)``), as in Niekum's MATLAB code. ``radius = 0``
    returns a copy.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"values must have shape (T, D), got {values.shape}")
    if radius < 0 or int(radius) != radius:
        raise ValueError(f"radius must be an integer >= 0, got {radius}")
    radius = int(radius)
    if radius == 0:
        return values.copy()
    t = values.shape[0]
    cumulative = np.vstack([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    k = np.arange(t)
    lo = np.maximum(k - radius, 0)
    hi = np.minimum(k + radius, t - 1) + 1
    return (cumulative[hi] - cumulative[lo]) / (hi - lo)[:, None]


def first_difference_scale(series: Sequence[np.ndarray], *, across_junctions: bool = False) -> np.ndarray:
    """``(D,)`` standard deviation (ddof 1, as MATLAB ``var``) of the first differences of each dimension.

    Args:
        series: ``(T_i, D)`` arrays.
        across_junctions: ``False``: differences within each sequence only. ``True``: Niekum's
            formula, differences of the concatenation, which also counts the jump from the end
            of one sequence to the start of the next (bparhmm.md §3 "Known flaw").

    Dimensions that never move (:func:`still_dimensions` in every sequence; e.g. a gripper never
    used), or whose differences have no spread (all equal up to rounding), get scale 1, so
    normalising centres them instead of dividing by round-off (values of about ±268 came out).
    """
    arrays = [np.asarray(s, dtype=np.float64) for s in series]
    if across_junctions:
        differences = np.diff(np.concatenate(arrays, axis=0), axis=0)
    else:
        differences = np.concatenate([np.diff(a, axis=0) for a in arrays], axis=0)
    if differences.shape[0] < 2:
        raise ValueError(f"need at least 2 first differences to estimate the scale, got {differences.shape[0]} (sequences too short)")
    scale = np.std(differences, axis=0, ddof=1)
    spread = (scale > 1e-9 * np.max(np.abs(differences), axis=0)) & ~still_dimensions(arrays).all(axis=0)
    return np.where(spread, scale, 1.0)


#: A dimension of a series is still when its range is at most this fraction of its magnitude (at least 1).
#: Forward kinematics, slerp and smoothing of a constant leave round-off of ~1e-16 relative (float64
#: epsilon 2.2e-16, a few operations deep); 1e-9 is a million times that and still far below any
#: real motion in lfud's units (1 nm, 1e-9 of a unit quaternion, 1e-9 of the gripper's range). The
#: floor of 1 on the magnitude is for values near 0 (qx of an upright tool), whose round-off comes
#: from computations on values of order 1.
STILL_TOLERANCE = 1e-9


def still_dimensions(series: Sequence[np.ndarray]) -> np.ndarray:
    """``(N, D)`` bool: per ``(T_i, D)`` series, which dimensions never move (range <= :data:`STILL_TOLERANCE` x max(1, max |value|))."""
    rows = []
    for s in series:
        s = np.asarray(s, dtype=np.float64)
        rows.append(np.ptp(s, axis=0) <= STILL_TOLERANCE * np.maximum(1.0, np.max(np.abs(s), axis=0)))
    return np.array(rows, dtype=bool).reshape(len(rows), -1)


def episode_name(demo: Demonstration, index: int) -> int | str:
    """How messages name ``demo``, the ``index``-th input: its dataset episode, or ``#<index>`` when it has none."""
    return demo.episode_index if demo.episode_index >= 0 else f"#{index}"


def check_motion(series: Sequence[np.ndarray], demos: Sequence[Demonstration], names: Sequence[str]) -> None:
    """Refuse a demonstration in which nothing moves; warn about a dimension that moves in none.

    Raises:
        InputError: naming the episodes (``Demonstration.episode_index``) whose every dimension is still.
    Warns:
        UserWarning: once, naming the dimensions still in every demonstration (they get scale 1 and
        carry no information for the segmenter).
    """
    still = still_dimensions(series)
    episodes = [episode_name(d, i) for i, d in enumerate(demos)]
    # a single step cannot move: too short, which the segmenter says (with the length it needs)
    frozen = [str(e) for e, row, s in zip(episodes, still, series) if row.all() and len(s) > 1]
    if frozen:
        raise InputError(
            f"episode{'s' if len(frozen) > 1 else ''} {', '.join(frozen)}: no motion at all (every dimension of "
            f"{', '.join(names)} stays within {STILL_TOLERANCE:g} of its magnitude); a demonstration must move: leave it out (dataset.episodes=[...])"
        )
    idle = [names[d] for d in np.flatnonzero(still.all(axis=0))]
    if idle:  # one warning for all of them: a tool pose of positions only has four still quaternion elements
        which = f"dimension '{idle[0]}' never moves" if len(idle) == 1 else f"dimensions {', '.join(repr(n) for n in idle)} never move"
        warnings.warn(
            f"{which} in episodes {', '.join(str(e) for e in episodes)} (range within {STILL_TOLERANCE:g} of "
            f"{'its' if len(idle) == 1 else 'their'} magnitude): "
            f"{'it is' if len(idle) == 1 else 'they are'} centred, not scaled, and tell{'s' * (len(idle) == 1)} the segmenter nothing",
            UserWarning, stacklevel=2,  # one place (Preprocessor.transform): shown once though learn() preprocesses twice
        )


@dataclass(frozen=True)
class PreprocessedDemos:
    """Preprocessed demonstrations, index-aligned with the input sequence.

    Attributes:
        timestamps: per demo, ``(T'_i,)`` seconds from the demo start of each resampled step.
        raw: per demo, ``(T'_i, D)`` resampled, smoothed series in physical units.
        normalized: per demo, ``(T'_i, D)`` ``(raw - mean) / scale``: what segmenters consume.
        mean: ``(D,)`` mean of all raw series concatenated.
        scale: ``(D,)`` standard deviation of first differences (see :func:`first_difference_scale`).
        original_timestamps: per demo, ``(T_i,)`` seconds of the demonstration's own samples.
        dimension_names: the ``D`` names, a prefix of :data:`DIMENSION_NAMES`.
        segmented_dimensions: the columns the segmenter sees (:attr:`segmenter_input`); ``None``: all.
    """

    timestamps: list[np.ndarray]
    raw: list[np.ndarray]
    normalized: list[np.ndarray]
    mean: np.ndarray
    scale: np.ndarray
    original_timestamps: list[np.ndarray]
    dimension_names: tuple[str, ...]
    segmented_dimensions: tuple[int, ...] | None = None

    @property
    def segmenter_input(self) -> list[np.ndarray]:
        """Per demo ``(T'_i, D')``: the normalised series in the columns the segmenter is given."""
        if self.segmented_dimensions is None:
            return self.normalized
        return [series[:, list(self.segmented_dimensions)] for series in self.normalized]

    def __len__(self) -> int:
        return len(self.raw)

    @property
    def statistics(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mean (D,), scale (D,))``, to normalise other demonstrations the same way."""
        return self.mean.copy(), self.scale.copy()

    def normalize(self, raw: np.ndarray) -> np.ndarray:
        """``(..., D)`` raw values to normalised ones."""
        return (np.asarray(raw, dtype=np.float64) - self.mean) / self.scale

    def denormalize(self, normalized: np.ndarray) -> np.ndarray:
        """``(..., D)`` normalised values back to physical units."""
        return np.asarray(normalized, dtype=np.float64) * self.scale + self.mean

    def nearest_steps(self, demo_index: int) -> np.ndarray:
        """``(T_i,)`` index of the resampled step nearest in time to each original sample (ties: earlier)."""
        self._check_index(demo_index)
        return _nearest_indices(self.timestamps[demo_index], self.original_timestamps[demo_index])

    def nearest_original_samples(self, demo_index: int) -> np.ndarray:
        """``(T'_i,)`` index of the original sample nearest in time to each resampled step (ties: earlier)."""
        self._check_index(demo_index)
        return _nearest_indices(self.original_timestamps[demo_index], self.timestamps[demo_index])

    def labels_to_original(self, labels: np.ndarray, demo_index: int) -> np.ndarray:
        """Per-step labels ``(T'_i,)`` at the resampled rate to ``(T_i,)`` at the demo's own rate.

        Each original sample takes the label of the resampled step nearest in time.
        """
        self._check_index(demo_index)
        labels = np.asarray(labels)
        expected = self.timestamps[demo_index].shape
        if labels.shape != expected:
            raise ValueError(f"labels for demo {demo_index} must have shape {expected} (one per resampled step), got {labels.shape}")
        return labels[self.nearest_steps(demo_index)]

    def _check_index(self, demo_index: int) -> None:
        if not 0 <= demo_index < len(self.raw):
            raise IndexError(f"demo_index {demo_index} out of range for {len(self.raw)} demonstrations")


def labels_at_steps(labels: Sequence[np.ndarray], source: PreprocessedDemos, target: PreprocessedDemos) -> list[np.ndarray]:
    """Per-step labels on ``source``'s steps (``labels[i].shape == source.timestamps[i].shape``) moved onto
    ``target``'s steps of the same demonstrations: each target step takes the label of the source step
    nearest in time (ties: the earlier). A finer target keeps every constant-label run."""
    if len(labels) != len(source) or len(source) != len(target):
        raise ValueError(f"need one label sequence per demonstration of both: {len(labels)} labels, {len(source)} and {len(target)} demonstrations")
    out = []
    for i, (lab, src, dst) in enumerate(zip(labels, source.timestamps, target.timestamps)):
        lab = np.asarray(lab)
        if lab.shape != src.shape:
            raise ValueError(f"labels[{i}] has shape {lab.shape}, expected {src.shape} (one per source step)")
        out.append(lab[_nearest_indices(src, dst)])
    return out


def _nearest_indices(grid: np.ndarray, times: np.ndarray) -> np.ndarray:
    """For each of ``times``, the index of the nearest point of the increasing ``grid`` (ties: earlier)."""
    if len(grid) == 1:
        return np.zeros(len(times), dtype=np.int64)
    right = np.clip(np.searchsorted(grid, times, side="left"), 1, len(grid) - 1)
    left = right - 1
    return np.where(grid[right] - times < times - grid[left], right, left)


def _check_series(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or times.shape != (values.shape[0],):
        raise ValueError(f"expected times (T,) and values (T, D), got {times.shape} and {values.shape}")
    if values.shape[0] == 0:
        raise ValueError("cannot resample an empty series")
    if np.any(np.diff(times) <= 0):
        raise ValueError("times must be strictly increasing")
    return times, values


class Preprocessor:
    """Niekum's demonstration preprocessing, configurable.

    Args:
        rate_hz: resampling rate (Hz); ``None`` keeps each demonstration's own samples.
        smoothing_radius: moving-average radius in resampled steps (window ``2r + 1``,
            truncated at the ends); 0 turns smoothing off. Default 3 (0.7 s at 10 Hz); Niekum
            used 10 (2.1 s), which blurs sub-second skills such as the twitch into their
            neighbours (``conf/preprocess/default.yaml`` says how 3 was chosen).
        normalize: centre and scale (``False``: ``normalized`` equals ``raw``, mean 0, scale 1).
        junction_differences: ``False`` (default): scale from first differences within each
            demonstration. ``True``: Niekum's formula over the concatenation, junction jumps
            included (the ``niekum2013`` preset).
        include_gripper: append the gripper opening as the 8th dimension.
        use_recorded_ee_pose: take the tool pose from ``Demonstration.ee_pose`` instead of
            recomputing it from the joints by forward kinematics. A demonstration of no known robot
            (``Demonstration.robot`` empty: a dataset lfud did not record, read through a mapping)
            that has a tool pose always uses it.
        align_quaternion_signs: flip whole demonstrations so each one's mean quaternion lies in
            the same hemisphere as the first demonstration's; without it the same orientation
            can appear as ``q`` in one demonstration and ``-q`` in another.
        segment_orientation: give the segmenter the tool orientation (``qx .. qw``; default). ``None``:
            unless the demonstrations' robot holds it (``tool_orientation: held`` in its description, as
            MetaWorld's Sawyer), where it only wobbles with the motion. Not the default: on MetaWorld
            (seed 0) it raised replay from 38 to 73 of 100 assembly trials but left pick-place's carry to
            the goal a label of its own in each demonstration, without a frame, and pick-place fell from
            100 to 0. The orientation stays in every other output (frames, skills).
        examples_rate_hz: rate (Hz) the skill examples are cut at, their policies fitted at and replay plans
            at (:meth:`examples_preprocessor`); ``None``, or a rate not above ``rate_hz``, uses the
            segmentation's steps. Segmentation needs few steps (its cost grows with them), a motion
            primitive needs enough to keep a sub-second approach and grasp: on MetaWorld's 2-5 s
            demonstrations, 10 Hz examples lost the grasp in 6 of 10 replays of assembly's demonstrations
            in their own configurations, 40 Hz in none (true-phase segments, ``tools/results/metaworld_examples_rate_pooled_frames.md``).
            ``conf/preprocess/default.yaml`` sets 40 Hz (the PR2 whiteboard survey: 100 of 100 either way);
            the class default ``None`` is the paper's (examples at the segmentation's 10 Hz).
        gripper_boundaries: make every grasp and release a segment boundary after segmentation
            (:func:`lfud.segmentation.split_at_gripper_events`; needs ``include_gripper``). ``conf/preprocess/default.yaml``
            turns it on; the class default ``False`` is the paper's (the segmenter's boundaries only).
    """

    def __init__(
        self,
        rate_hz: float | None = 10.0,
        smoothing_radius: int = 3,
        normalize: bool = True,
        junction_differences: bool = False,
        include_gripper: bool = True,
        use_recorded_ee_pose: bool = False,
        align_quaternion_signs: bool = True,
        segment_orientation: bool | None = True,
        examples_rate_hz: float | None = None,
        gripper_boundaries: bool = False,
    ) -> None:
        self.rate_hz = rate_hz
        self.smoothing_radius = smoothing_radius
        self.normalize = normalize
        self.junction_differences = junction_differences
        self.include_gripper = include_gripper
        self.use_recorded_ee_pose = use_recorded_ee_pose
        self.align_quaternion_signs = align_quaternion_signs
        self.segment_orientation = segment_orientation
        self.examples_rate_hz = examples_rate_hz
        self.gripper_boundaries = gripper_boundaries

    def transform(
        self,
        demos: Sequence[Demonstration],
        statistics: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> PreprocessedDemos:
        """Preprocess ``demos`` together.

        Args:
            demos: the demonstrations (at least one).
            statistics: ``(mean (D,), scale (D,))`` to normalise with (e.g. a previous result's
                :attr:`PreprocessedDemos.statistics`); ``None`` computes them from ``demos``.
        """
        self.check_params()
        if len(demos) == 0:
            raise ValueError("need at least one demonstration")
        original_times, times, raw = [], [], []
        for i, demo in enumerate(demos):
            if not isinstance(demo, Demonstration):
                raise TypeError(f"demos[{i}] is a {type(demo).__name__}, expected lfud.demonstration.Demonstration")
            self._check_finite(demo, i)
            t_orig, t_new, series = self._series(demo, i)
            original_times.append(t_orig)
            times.append(t_new)
            raw.append(series)
        if self.align_quaternion_signs:
            reference = raw[0][:, _QUAT].mean(axis=0)
            for series in raw:
                if np.dot(series[:, _QUAT].mean(axis=0), reference) < 0:
                    series[:, _QUAT] *= -1.0
        dims = len(DIMENSION_NAMES) if self.include_gripper else len(DIMENSION_NAMES) - 1
        if statistics is not None:
            mean, scale = (np.asarray(s, dtype=np.float64) for s in statistics)
            if mean.shape != (dims,) or scale.shape != (dims,) or np.any(scale <= 0):
                raise ValueError(
                    f"statistics must be (mean ({dims},), scale ({dims},)) with scale > 0, got shapes {mean.shape}, {scale.shape}"
                )
        elif self.normalize:
            mean = np.concatenate(raw, axis=0).mean(axis=0)
            scale = first_difference_scale(raw, across_junctions=self.junction_differences)  # first: "too short" says more than "still"
            check_motion(raw, demos, DIMENSION_NAMES[:dims])
        else:
            mean, scale = np.zeros(dims), np.ones(dims)
        normalized = [(series - mean) / scale for series in raw]
        return PreprocessedDemos(
            timestamps=times,
            raw=raw,
            normalized=normalized,
            mean=mean,
            scale=scale,
            original_timestamps=original_times,
            dimension_names=DIMENSION_NAMES[:dims],
            segmented_dimensions=None if self._segments_orientation(demos) else tuple(d for d in range(dims) if d not in range(3, 7)),
        )

    def _segments_orientation(self, demos: Sequence[Demonstration]) -> bool:
        """:attr:`segment_orientation`, or by default whether any demonstration's robot commands its tool orientation."""
        if self.segment_orientation is not None:
            return bool(self.segment_orientation)
        from lfud.robot import load_description

        return not all(d.robot and load_description(d.robot).tool_orientation == "held" for d in demos)

    def _series(self, demo: Demonstration, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(T,)`` original times, ``(T',)`` resampled times, ``(T', D)`` raw series of one demo."""
        pose = self._tool_pose(demo, index)
        t_orig = demo.timestamps
        t_new = t_orig.copy() if self.rate_hz is None else resample_times(demo.duration, self.rate_hz)
        quaternions = make_quaternions_continuous(normalize_quaternions(pose[:, 3:]))
        columns = [resample_linear(t_orig, pose[:, :3], t_new), resample_quaternions(t_orig, quaternions, t_new)]
        if self.include_gripper:
            columns.append(resample_linear(t_orig, demo.gripper[:, None], t_new))
        series = np.hstack(columns)
        if self.smoothing_radius > 0:
            series = moving_average(series, self.smoothing_radius)
            # The average of neighbouring unit quaternions is shorter than 1; bring it back to a rotation.
            series[:, _QUAT] = make_quaternions_continuous(normalize_quaternions(series[:, _QUAT]))
        return t_orig, t_new, series

    def _check_finite(self, demo: Demonstration, index: int) -> None:
        """Refuse a NaN or infinity in what :meth:`_series` reads of ``demo``, naming its episode, frame and element.

        Any dataset plugin's demonstrations pass here (not only :func:`lfud.dataset.load_demonstrations`'s,
        which checks at load): one non-finite value would otherwise spread through the normalisation
        statistics into every demonstration's series.
        """
        episode = episode_name(demo, index)
        if not (np.isfinite(demo.fps) and demo.fps > 0):
            raise InputError(f"episode {episode}: fps is {demo.fps} (expected a finite rate > 0 Hz)")
        inputs = [("ee_pose", demo.ee_pose, DIMENSION_NAMES[:7])] if self._recorded_pose(demo) else [("joint_positions", demo.joint_positions, demo.joint_names or None)]
        if self.include_gripper:
            inputs.append(("gripper", demo.gripper, None))
        for name, values, names in inputs:
            found = first_non_finite(values, names) if values is not None else None
            if found is not None:
                frame, what = found
                raise InputError(f"episode {episode}, frame {frame}: {name} {what}")

    def _recorded_pose(self, demo: Demonstration) -> bool:
        """Whether ``demo``'s tool pose is its recorded one: asked for, or the only one (no known robot to compute it)."""
        return self.use_recorded_ee_pose or (not demo.robot and demo.ee_pose is not None)

    def num_steps(self, demo: Demonstration) -> int:
        """How many steps :meth:`transform` makes of ``demo`` (its frames, or its duration at ``rate_hz``)."""
        return demo.num_steps if self.rate_hz is None else len(resample_times(demo.duration, self.rate_hz))

    def _tool_pose(self, demo: Demonstration, index: int) -> np.ndarray:
        if self._recorded_pose(demo):
            if demo.ee_pose is None:
                raise ValueError(f"demos[{index}] has no ee_pose but use_recorded_ee_pose=True")
            return demo.ee_pose
        from lfud.kinematics import kinematics_of  # torch and the kinematic source parse only when needed
        from lfud.robot import RobotDescriptionError

        episode = episode_name(demo, index)
        if not demo.robot:
            raise InputError(f"episode {episode}: its robot is not known (no robot_type in the dataset) and it has no recorded tool pose, "
                             "so its tool pose cannot be computed from its joints; read the dataset through a mapping that names its robot "
                             "(dataset=lerobot dataset.robot=...)")
        try:
            arm = kinematics_of(demo.robot)
        except RobotDescriptionError as err:
            raise InputError(f"episode {episode}: {err}; or use the recorded tool pose (preprocess.use_recorded_ee_pose=true)") from None
        if demo.joint_positions.shape[1] != arm.num_joints or (demo.joint_names and demo.joint_names != arm.joint_names):
            raise InputError(f"episode {episode}: its joints {list(demo.joint_names) or demo.joint_positions.shape[1]} are not the "
                             f"{arm.num_joints} arm joints {list(arm.joint_names)} of the robot {demo.robot!r}")
        return arm.forward(demo.joint_positions)

    def examples_preprocessor(self, smoothing_radius: int = 0) -> "Preprocessor":
        """The same preprocessing at the examples' rate (:attr:`examples_rate_hz`), unsmoothed by default.

        Its steps are the segmentation's when :attr:`examples_rate_hz` is ``None`` or not above
        :attr:`rate_hz` (or :attr:`rate_hz` is ``None``: the demonstrations' own samples).
        """
        finer = copy.copy(self)
        if self.examples_rate_hz is not None and self.rate_hz is not None and self.examples_rate_hz > self.rate_hz:
            finer.rate_hz = self.examples_rate_hz
        finer.smoothing_radius, finer.examples_rate_hz = smoothing_radius, None
        return finer

    def check_params(self) -> None:
        if self.rate_hz is not None and not self.rate_hz > 0:
            raise ConfigError(f"rate_hz must be > 0 or None, got {self.rate_hz}")
        if self.examples_rate_hz is not None and not (isinstance(self.examples_rate_hz, (int, float)) and self.examples_rate_hz > 0):
            raise ConfigError(f"examples_rate_hz must be > 0 or None, got {self.examples_rate_hz!r}")
        if self.smoothing_radius < 0 or int(self.smoothing_radius) != self.smoothing_radius:
            raise ConfigError(f"smoothing_radius must be an integer >= 0, got {self.smoothing_radius}")
