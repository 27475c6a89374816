"""ArUco perception from the head RGB-D camera, with the tag pose refined on the depth image.

As in Niekum (2013), whose AR-tag tracker (Alvar) refined each tag's pose with the Kinect's depth
points on the tag, every tag goes through three steps:

1. **Detection** (:class:`cv2.aruco.ArucoDetector`, corner refinement chosen by name): four
   corners in OpenCV's order TL, TR, BR, BL (pixel-centre coordinates).
2. **PnP** (``cv2.solvePnP`` with ``SOLVEPNP_IPPE_SQUARE``) from the four corners and the tag's
   side: the pose a monocular tracker would report (method ``"aruco_pnp"``). Small, far tags make
   it range-biased by 1–2 % (the detected corners sit ~0.5 px inside the true outline) and prone
   to the planar-pose flip of the normal (``reference/simulation.md`` §6).
3. **Depth-plane refinement** (method ``"aruco_depth"``): the depth pixels inside the detected
   quad (shrunk by ``mask_shrink`` about its centre, away from the tag's border) are
   back-projected and a plane is fitted to them by total least squares, rejecting outliers beyond
   ``outlier_sigma`` robust standard deviations (MAD) and refitting until the inlier set is
   stable. The tag's **normal** is the plane's (turned towards the camera); its **centre** is the
   ray through the intersection of the quad's diagonals (the image of the square's centre under
   perspective) met with the plane; its **in-plane rotation** comes from the corner order: the
   corners are back-projected onto the plane and the x axis is the mean of the TL→TR and BL→BR
   edges (with the y edges, turned by 90°, averaged in). Nothing is taken from the PnP rotation,
   which can flip.

The tag pose in the camera frame is then expressed in the torso frame with the camera's pose
(:attr:`lfud.robot.CameraFrame.pose`) and mapped to its object through the ``tags`` table.

**Quality** (in ``[0, 1]``) is the product of agreement factors, each ``1 / (1 + (e / scale)²)``
(1 when perfect, 0.5 when the error equals its scale):

* reprojection: RMS distance (px) between the detected corners and the reported pose's projected
  corners, scale :data:`REPROJECTION_SCALE_PX`. For a depth-refined pose this is a real
  cross-check of depth against the image (a range error of 2 % moves a 30 px tag's corners by
  0.3 px);
* ``"aruco_depth"`` only: plane-fit RMS of the inliers, scale :data:`PLANE_RMS_SCALE_M`, times
  the inlier fraction of the masked depth pixels;
* ``"aruco_pnp"`` only: a factor :data:`PNP_ONLY_QUALITY` (range bias and flips are invisible
  in its own reprojection error).

A tag that is not detected gives ``pose=None``, ``quality=0`` and ``method="aruco"``; an id that is
not in the table is ignored with a logged warning (once per id per call).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from lfud.errors import ConfigError
from lfud.geometry import matrix_to_pose, pose_to_matrix
from lfud.perception import ObjectObservation

logger = logging.getLogger(__name__)

#: Quality scales (see the module docstring).
REPROJECTION_SCALE_PX = 2.0
PLANE_RMS_SCALE_M = 0.005
PNP_ONLY_QUALITY = 0.5
#: Consistency of the MAD with the standard deviation of a Gaussian.
_MAD_TO_SIGMA = 1.4826
#: The plane fit gives up when the viewing ray meets the plane this close to grazing (|cos| below).
_MIN_RAY_PLANE_COS = np.cos(np.radians(85.0))


@dataclass(frozen=True)
class TagSpec:
    """One row of the tag table: the object a tag id belongs to and the side of its black square (m)."""

    name: str
    tag_id: int
    size_m: float


@dataclass
class PlaneFit:
    """A plane ``n · p = offset`` fitted to ``(N, 3)`` points (camera frame, m).

    Attributes:
        normal: ``(3,)`` unit normal, pointing towards the camera (origin).
        centroid: ``(3,)`` mean of the inliers (a point on the plane).
        rms: RMS distance (m) of the inliers to the plane.
        inliers: ``(N,)`` bool mask of the points kept.
        iterations: refits done after the first fit.
    """

    normal: np.ndarray
    centroid: np.ndarray
    rms: float
    inliers: np.ndarray
    iterations: int

    @property
    def num_inliers(self) -> int:
        return int(self.inliers.sum())


def fit_plane_robust(points: np.ndarray, outlier_sigma: float = 2.5, max_iterations: int = 5,
                     initial: np.ndarray | None = None) -> PlaneFit:
    """Total-least-squares plane through ``points`` ``(N, 3)`` (m), N >= 3, with outlier rejection.

    The first plane is fitted to the ``initial`` points (``(N,)`` bool, default all; e.g. the
    middle of a tag, where border outliers cannot be: a plain fit to data with a large step edge
    can be tilted so far that no threshold separates the step). After each fit, points farther
    from the plane than ``outlier_sigma`` robust standard deviations (1.4826 × the median
    absolute distance of the ``initial`` points, so the scale does not shrink as the inlier set
    is trimmed) are dropped and the plane is refitted on the rest, until the inlier set stops
    changing or ``max_iterations`` refits were done. The normal is turned to point towards the
    origin (the camera).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 3:
        raise ValueError(f"points must be (N, 3) with N >= 3, got shape {points.shape}")
    if not outlier_sigma > 0:
        raise ConfigError(f"outlier_sigma must be > 0, got {outlier_sigma}")
    if initial is None:
        initial = np.ones(len(points), dtype=bool)
    initial = np.asarray(initial, dtype=bool)
    if initial.shape != (len(points),) or initial.sum() < 3:
        raise ValueError(f"initial must be a ({len(points)},) bool mask selecting >= 3 points, got shape {initial.shape} "
                         f"with {int(initial.sum())} selected")
    inliers = initial
    iterations = 0
    # Centre once (numerics) and keep the point outer products: every fit is then two small sums.
    offset = points.mean(axis=0)
    centred_all = points - offset
    while True:
        weights = inliers.astype(np.float64)
        count = weights.sum()
        mean = weights @ centred_all / count
        scatter = (centred_all * weights[:, None]).T @ centred_all - count * np.outer(mean, mean)
        # Smallest-eigenvalue eigenvector of the 3x3 scatter matrix = direction of least spread.
        _, vectors = np.linalg.eigh(scatter)
        normal = vectors[:, 0]
        distance = (centred_all - mean) @ normal
        if iterations == max_iterations:
            break
        scale = _MAD_TO_SIGMA * np.median(np.abs(distance[initial]))
        if scale == 0.0:  # most initial points exactly on the plane (noise-free data): tolerate rounding only
            scale = np.finfo(np.float64).eps * max(1.0, float(np.abs(points).max()))
        kept = np.abs(distance) <= outlier_sigma * scale
        if kept.sum() < 3 or np.array_equal(kept, inliers):
            break
        inliers = kept
        iterations += 1
    centroid = mean + offset
    if normal @ centroid > 0:
        normal = -normal
    rms = float(np.sqrt(np.mean(distance[inliers] ** 2)))
    return PlaneFit(normal=normal, centroid=centroid, rms=rms, inliers=inliers, iterations=iterations)


def shrink_quad(corners: np.ndarray, shrink: float) -> np.ndarray:
    """``(4, 2)`` the quad ``corners`` (px) scaled by ``shrink`` about the mean of its corners."""
    centre = corners.mean(axis=0)
    return centre + shrink * (corners - centre)


def inside_quad(quad: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: the pixel centres ``(cols, rows)`` lie inside the convex quad ``(4, 2)`` (px)."""
    edges = np.roll(quad, -1, axis=0) - quad
    rel_u = cols[:, None] - quad[None, :, 0]
    rel_v = rows[:, None] - quad[None, :, 1]
    side = edges[None, :, 0] * rel_v - edges[None, :, 1] * rel_u  # z of edge × (pixel − vertex)
    return np.all(side >= 0, axis=1) | np.all(side <= 0, axis=1)


def quad_mask(corners: np.ndarray, shape: tuple[int, int], shrink: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixels inside the quad ``corners`` ``(4, 2)`` (px) shrunk by ``shrink`` about its mean.

    Returns ``(rows, cols)`` int arrays of the covered pixels of an image of ``shape`` ``(H, W)``.
    """
    shrunk = shrink_quad(corners, shrink)
    lo = np.maximum(np.floor(shrunk.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(shrunk.max(axis=0)).astype(int) + 1, [shape[1], shape[0]])
    if np.any(hi <= lo):
        return np.zeros(0, int), np.zeros(0, int)
    roi = np.zeros((hi[1] - lo[1], hi[0] - lo[0]), np.uint8)
    bits = 4  # sub-pixel vertex precision for fillConvexPoly
    vertices = np.round((shrunk - lo) * (1 << bits)).astype(np.int32)
    cv2.fillConvexPoly(roi, vertices, 1, lineType=cv2.LINE_8, shift=bits)
    rows, cols = np.nonzero(roi)
    return rows + lo[1], cols + lo[0]


def _marker_object_points(size: float) -> np.ndarray:
    """``(4, 3)`` corners TL, TR, BR, BL of a square of side ``size`` (m) in its marker frame."""
    h = size / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def _diagonal_intersection(corners: np.ndarray) -> np.ndarray:
    """``(2,)`` pixel where the diagonals TL–BR and TR–BL of a quad ``(4, 2)`` cross."""
    h = np.hstack([corners, np.ones((4, 1))])
    point = _cross(_cross(h[0], h[2]), _cross(h[1], h[3]))
    return point[:2] / point[2]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(v @ v)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two ``(3,)`` vectors (np.cross costs ~20 µs of overhead per call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class ArucoPerception:
    """Tag poses from the head RGB-D frame: ArUco detection, IPPE-square PnP, depth-plane refinement.

    Args:
        tags: the tag table, object name → ``{"id": int, "size": float}`` (side of the black
            square, m): the task's (``Task.tags``, e.g. :data:`lfud.plugins.tasks.whiteboard_survey.task.TAGS`),
            which the app passes in (``conf/perception/aruco.yaml`` says ``tags: ???``).
        dictionary: name of a predefined ArUco dictionary (``cv2.aruco.<name>``).
        corner_refinement: ``"NONE"``, ``"SUBPIX"``, ``"CONTOUR"`` or ``"APRILTAG"``
            (``cv2.aruco.CORNER_REFINE_<name>``).
        detector_parameters: other ``cv2.aruco.DetectorParameters`` fields to set, by name
            (e.g. ``{"adaptiveThreshWinSizeMin": 13}``); None keeps OpenCV's defaults.
        refine_with_depth: refine poses with the depth image (else every pose is PnP's).
        mask_shrink: the depth mask is the detected quad scaled by this about its centre (0, 1].
        outlier_sigma: plane-fit outlier threshold, in robust standard deviations.
        max_refits: most outlier-rejection refits of the plane.
        min_depth_points: fewest valid depth pixels (and plane inliers) for a depth refinement;
            with fewer the tag keeps its PnP pose.
    """

    def __init__(
        self,
        tags: Mapping[str, Mapping[str, float]],
        dictionary: str = "DICT_4X4_50",
        corner_refinement: str = "SUBPIX",
        detector_parameters: Mapping[str, float] | None = None,
        refine_with_depth: bool = True,
        mask_shrink: float = 0.9,
        outlier_sigma: float = 2.5,
        max_refits: int = 5,
        min_depth_points: int = 30,
    ) -> None:
        self.tags = tags
        self.dictionary = dictionary
        self.corner_refinement = corner_refinement
        self.detector_parameters = detector_parameters
        self.refine_with_depth = refine_with_depth
        self.mask_shrink = mask_shrink
        self.outlier_sigma = outlier_sigma
        self.max_refits = max_refits
        self.min_depth_points = min_depth_points
        self.detector_: cv2.aruco.ArucoDetector | None = None
        self.tag_table_: dict[int, TagSpec] | None = None
        self._tag_table_source: int | None = None
        self._detector_key: tuple | None = None

    # ------------------------------------------------------------------ set-up
    def tag_table(self) -> dict[int, TagSpec]:
        """The validated tag table, by tag id (built once per ``tags`` object: assign a new mapping to change it)."""
        if self.tag_table_ is not None and self._tag_table_source == id(self.tags):
            return self.tag_table_
        if not isinstance(self.tags, Mapping) or not self.tags:
            raise ConfigError(f"tags must be a non-empty mapping object name -> {{id, size}} (the task's tag table), got {self.tags!r}")
        table: dict[int, TagSpec] = {}
        for name, row in self.tags.items():
            if not isinstance(row, Mapping) or set(row) != {"id", "size"}:
                raise ConfigError(f"tags[{name!r}] must have exactly the keys 'id' and 'size' (m), got {row!r}")
            tag_id, size = row["id"], row["size"]
            if isinstance(tag_id, bool) or not isinstance(tag_id, (int, np.integer)) or tag_id < 0:
                raise ConfigError(f"tags[{name!r}]['id'] must be an int >= 0, got {tag_id!r}")
            if isinstance(size, bool) or not isinstance(size, (int, float)) or not 0 < size < 1:
                raise ConfigError(f"tags[{name!r}]['size'] must be the black square's side in metres, in (0, 1), got {size!r}")
            if int(tag_id) in table:
                raise ConfigError(f"tag id {tag_id} is given to both {table[int(tag_id)].name!r} and {name!r}")
            table[int(tag_id)] = TagSpec(str(name), int(tag_id), float(size))
        self.tag_table_, self._tag_table_source = table, id(self.tags)
        return table

    def _detector(self) -> cv2.aruco.ArucoDetector:
        overrides = dict(self.detector_parameters or {})
        key = (self.dictionary, self.corner_refinement, tuple(sorted(overrides.items())))
        if self.detector_ is not None and self._detector_key == key:
            return self.detector_
        dict_id = getattr(cv2.aruco, str(self.dictionary), None)
        if not str(self.dictionary).startswith("DICT_") or not isinstance(dict_id, int):
            known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
            raise ConfigError(f"unknown ArUco dictionary {self.dictionary!r}; expected one of {known}")
        method = getattr(cv2.aruco, f"CORNER_REFINE_{self.corner_refinement}", None)
        if not isinstance(method, int):
            known = sorted(n[len("CORNER_REFINE_"):] for n in dir(cv2.aruco) if n.startswith("CORNER_REFINE_"))
            raise ConfigError(f"unknown corner_refinement {self.corner_refinement!r}; expected one of {known}")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = method
        for name, value in overrides.items():
            if name == "cornerRefinementMethod":
                raise ConfigError("set the corner refinement with corner_refinement, not detector_parameters")
            if name.startswith("_") or not hasattr(params, name):
                known = sorted(n for n in dir(params) if not n.startswith("_"))
                raise ConfigError(f"detector_parameters: cv2.aruco.DetectorParameters has no field {name!r}; expected one of {known}")
            try:
                setattr(params, name, value)
            except TypeError as err:
                raise ConfigError(f"detector_parameters[{name!r}] = {value!r} has the wrong type for "
                                 f"cv2.aruco.DetectorParameters.{name} ({type(getattr(params, name)).__name__})") from err
        self.detector_ = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dict_id), params)
        self._detector_key = key
        return self.detector_

    def _check_settings(self) -> None:
        if not 0 < self.mask_shrink <= 1:
            raise ConfigError(f"mask_shrink must be in (0, 1], got {self.mask_shrink}")
        if not self.outlier_sigma > 0:
            raise ConfigError(f"outlier_sigma must be > 0, got {self.outlier_sigma}")
        if int(self.max_refits) != self.max_refits or self.max_refits < 0:
            raise ConfigError(f"max_refits must be an int >= 0, got {self.max_refits}")
        if int(self.min_depth_points) != self.min_depth_points or self.min_depth_points < 3:
            raise ConfigError(f"min_depth_points must be an int >= 3 (a plane needs 3 points), got {self.min_depth_points}")

    # ------------------------------------------------------------------ perception
    def perceive(self, backend, frame=None) -> dict[str, ObjectObservation]:
        """One :class:`~lfud.perception.ObjectObservation` per object of the tag table.

        Args:
            backend: the robot; only used for :meth:`~lfud.robot.RobotBackend.camera_frame` when
                ``frame`` is None (never for ground truth).
            frame: a :class:`lfud.robot.CameraFrame` already taken.
        Returns:
            By object name: the tag pose ``(7,)`` in the torso frame, ``method`` ``"aruco_depth"``
            or ``"aruco_pnp"``, ``quality`` (module docstring) and ``details`` (``corners`` ``(4, 2)``
            px, ``reprojection_error_px``, ``pnp_reprojection_error_px``, ``pnp_pose`` ``(7,)``,
            ``depth_refinement`` (``"ok"`` or why not), plane ``plane_rms_m``, ``plane_inliers``,
            ``depth_points``, ``pnp_depth_normal_angle_deg``); a tag not seen: ``pose=None``,
            ``quality=0``.
        """
        table = self.tag_table()
        self._check_settings()
        if frame is None:
            frame = backend.camera_frame()
        rgb, depth, intrinsics, camera_pose = _check_frame(frame)
        camera_in_torso = pose_to_matrix(camera_pose)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        corners_list, ids, _ = self._detector().detectMarkers(gray)
        ids = [] if ids is None else [int(i) for i in np.asarray(ids).ravel()]

        results: dict[str, ObjectObservation] = {}
        unknown: set[int] = set()
        for tag_id, corners in zip(ids, corners_list):
            spec = table.get(tag_id)
            if spec is None:
                if tag_id not in unknown:
                    logger.warning("ArUco tag id %d seen in the image is not in the tag table (ids %s); ignored",
                                   tag_id, sorted(table))
                    unknown.add(tag_id)
                continue
            obs = self._observe_tag(spec, np.asarray(corners, dtype=np.float64).reshape(4, 2), depth, intrinsics, camera_in_torso)
            previous = results.get(spec.name)
            if previous is not None:
                logger.warning("ArUco tag id %d (%s) detected more than once; keeping the detection of higher quality",
                               tag_id, spec.name)
                if previous.quality >= obs.quality:
                    continue
            results[spec.name] = obs
        missing = {s.name: ObjectObservation(name=s.name, pose=None, method="aruco", quality=0.0,
                                             details={"tag_id": s.tag_id, "reason": "tag not detected"})
                   for s in table.values() if s.name not in results}
        return {s.name: results.get(s.name) or missing[s.name] for s in table.values()}

    def _observe_tag(self, spec: TagSpec, corners: np.ndarray, depth: np.ndarray, intrinsics: np.ndarray,
                     camera_in_torso: np.ndarray) -> ObjectObservation:
        """Pose of one detected tag (``corners`` ``(4, 2)`` px; ``camera_in_torso`` ``(4, 4)``): PnP,
        then (if possible) the depth-plane refinement."""
        object_points = _marker_object_points(spec.size_m)
        ok, rvec, tvec = cv2.solvePnP(object_points, corners, intrinsics, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not ok:  # pragma: no cover - IPPE_SQUARE solves any non-degenerate quad
            raise RuntimeError(f"solvePnP failed for tag {spec.tag_id} with corners {corners.tolist()}")
        rot_pnp = cv2.Rodrigues(rvec)[0]
        tag_in_camera_pnp = _rt_to_matrix(rot_pnp, tvec.ravel())
        pnp_pose = matrix_to_pose(camera_in_torso @ tag_in_camera_pnp)
        pnp_error = _reprojection_rms(tag_in_camera_pnp, object_points, corners, intrinsics)
        details: dict = {"tag_id": spec.tag_id, "size_m": spec.size_m, "corners": corners.copy(),
                         "pnp_pose": pnp_pose, "pnp_reprojection_error_px": pnp_error}

        refined = None
        if not self.refine_with_depth:
            details["depth_refinement"] = "disabled"
        else:
            refined, reason = self._refine_with_depth(corners, depth, intrinsics, details)
            details["depth_refinement"] = reason
        if refined is None:
            details["reprojection_error_px"] = pnp_error
            quality = PNP_ONLY_QUALITY * _agreement(pnp_error, REPROJECTION_SCALE_PX)
            return ObjectObservation(spec.name, pnp_pose, "aruco_pnp", float(quality), details)

        error = _reprojection_rms(refined, object_points, corners, intrinsics)
        details["reprojection_error_px"] = error
        details["pnp_depth_normal_angle_deg"] = float(np.degrees(np.arccos(np.clip(rot_pnp[:, 2] @ refined[:3, 2], -1.0, 1.0))))
        quality = (_agreement(error, REPROJECTION_SCALE_PX) * _agreement(details["plane_rms_m"], PLANE_RMS_SCALE_M)
                   * details["plane_inliers"] / details["depth_points"])
        pose = matrix_to_pose(camera_in_torso @ refined)
        return ObjectObservation(spec.name, pose, "aruco_depth", float(np.clip(quality, 0.0, 1.0)), details)

    def _refine_with_depth(self, corners: np.ndarray, depth: np.ndarray, intrinsics: np.ndarray,
                           details: dict) -> tuple[np.ndarray | None, str]:
        """``(4, 4)`` tag-in-camera transform from the depth plane and the corner order, or
        ``(None, reason)``; fills the plane figures into ``details``."""
        rows, cols = quad_mask(corners, depth.shape, self.mask_shrink)
        z = depth[rows, cols].astype(np.float64)
        valid = np.isfinite(z) & (z > 0)
        details["depth_points"] = int(valid.sum())
        if valid.sum() < self.min_depth_points:
            return None, f"too few depth points ({int(valid.sum())} < min_depth_points={self.min_depth_points})"
        k_inv = np.linalg.inv(intrinsics)
        pixels = np.stack([cols[valid], rows[valid], np.ones(int(valid.sum()))], axis=1).astype(np.float64)
        # z-depth: the point is the ray K⁻¹(u, v, 1) scaled so its z equals the depth.
        rays = pixels @ k_inv.T
        points = rays * (z[valid] / rays[:, 2])[:, None]
        # Start from the middle of the tag (half the mask): outliers come from its border.
        core = inside_quad(shrink_quad(corners, self.mask_shrink / 2), cols[valid], rows[valid])
        plane = fit_plane_robust(points, self.outlier_sigma, int(self.max_refits), initial=core if core.sum() >= 3 else None)
        details.update(plane_rms_m=plane.rms, plane_inliers=plane.num_inliers, plane_refits=plane.iterations)
        if plane.num_inliers < self.min_depth_points:
            return None, f"too few plane inliers ({plane.num_inliers} < min_depth_points={self.min_depth_points})"

        def on_plane(pixel_uv: np.ndarray) -> np.ndarray | None:
            ray = k_inv @ np.append(pixel_uv, 1.0)
            cos = plane.normal @ _unit(ray)
            if abs(cos) < _MIN_RAY_PLANE_COS:
                return None
            return ray * (plane.normal @ plane.centroid) / (plane.normal @ ray)

        centre = on_plane(_diagonal_intersection(corners))
        corner_points = [on_plane(c) for c in corners]
        if centre is None or any(p is None for p in corner_points) or centre[2] <= 0:
            return None, "the tag plane is seen edge-on (viewing rays nearly parallel to it)"
        tl, tr, br, bl = corner_points
        normal = plane.normal
        x_edges = (tr - tl) + (br - bl)
        y_edges = (tl - bl) + (tr - br)
        x_edges -= (x_edges @ normal) * normal
        y_edges -= (y_edges @ normal) * normal
        x_axis = _unit(_unit(x_edges) + _unit(_cross(y_edges, normal)))
        y_axis = _cross(normal, x_axis)
        return _rt_to_matrix(np.column_stack([x_axis, y_axis, normal]), centre), "ok"


def _rt_to_matrix(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def _reprojection_rms(tag_in_camera: np.ndarray, object_points: np.ndarray, corners: np.ndarray, intrinsics: np.ndarray) -> float:
    """RMS pixel distance between ``corners`` ``(4, 2)`` and the tag model projected at ``tag_in_camera`` ``(4, 4)``."""
    points = object_points @ tag_in_camera[:3, :3].T + tag_in_camera[:3, 3]
    uvw = points @ intrinsics.T
    projected = uvw[:, :2] / uvw[:, 2:]
    return float(np.sqrt(np.mean(np.sum((projected - corners) ** 2, axis=1))))


def _agreement(error: float, scale: float) -> float:
    """``1 / (1 + (error / scale)²)``: 1 for no error, 0.5 at ``error == scale``."""
    return 1.0 / (1.0 + (error / scale) ** 2)


def _check_frame(frame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(rgb, depth, K, camera pose)`` of a :class:`lfud.robot.CameraFrame`, validated."""
    for attr in ("rgb", "depth", "intrinsics", "pose"):
        if not hasattr(frame, attr):
            raise TypeError(f"frame must be a lfud.robot.CameraFrame (with rgb, depth, intrinsics, pose), got {type(frame).__name__}")
    rgb = np.asarray(frame.rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"frame.rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    depth = np.asarray(frame.depth)
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"frame.depth must be (H, W) = {rgb.shape[:2]} metres like the RGB image, got shape {depth.shape}")
    intrinsics = np.asarray(frame.intrinsics, dtype=np.float64)
    if intrinsics.shape != (3, 3) or not np.all(np.isfinite(intrinsics)) or intrinsics[2, 2] != 1 or np.any(intrinsics[2, :2]):
        raise ValueError(f"frame.intrinsics must be a finite (3, 3) pinhole matrix with last row (0, 0, 1), got {intrinsics!r}")
    pose = np.asarray(frame.pose, dtype=np.float64)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)) or abs(np.linalg.norm(pose[3:]) - 1) > 1e-6:
        raise ValueError(f"frame.pose must be a finite (7,) camera pose (x, y, z, qx, qy, qz, qw), got {pose!r}")
    return rgb, depth, intrinsics, pose
