"""Realistic RGB-D sensing for simulated camera frames: what a Kinect-v1-like sensor adds.

A renderer gives perfect images: depth exactly registered to colour, exact to float precision,
defined everywhere. :class:`SensorNoise` turns such a :class:`lfud.robot.CameraFrame` into what a
structured-light RGB-D camera delivers, so that perception is tested honestly:

* **axial depth noise**, Gaussian with ``σ(z) = 1.2 mm + 1.9 mm · (z − 0.4 m)²`` (the Kinect-v1
  model quoted in ``reference/simulation.md`` §6), then **quantisation** to ``depth_quantum_m``
  (1 mm);
* **RGB–depth misregistration**: the depth image is shifted by ``misregistration_px = (du, dv)``
  pixels relative to the colour image (a small calibration error of the depth camera's
  extrinsics, seen as an image shift); a fractional shift is bilinearly interpolated, so pixels at
  depth edges mix foreground and background like the Kinect's "flying pixels" (and missing depth
  grows by a pixel);
* **missing depth**: outside the working range ``depth_range_m``, where the shift brings in
  pixels from outside the image, and (optionally) at depth discontinuities larger than
  ``edge_dropout_m`` (the projector shadow / edge dropouts of structured light). Missing depth is
  ``NaN``;
* **image noise**: Gaussian, ``rgb_noise_std`` in 8-bit units, rounded and clipped to uint8.

Noise is drawn from an explicit numpy Generator: :meth:`SensorNoise.reset` seeds the stream
(``seed`` plus an optional key, e.g. a per-configuration number), and every :meth:`SensorNoise.apply`
draws the next frame's noise from it, so the same seed and key give the same frames.
"""

from __future__ import annotations

import numbers

import cv2
import numpy as np

from lfud.errors import ConfigError
from lfud.robot import CameraFrame

#: Kinect-v1 axial noise model ``σ(z) = a + b (z − z0)²``: a (m), b (1/m), z0 (m).
KINECT_SIGMA_BASE_M = 0.0012
KINECT_SIGMA_QUADRATIC_PER_M = 0.0019
KINECT_SIGMA_REFERENCE_M = 0.4


def kinect_depth_sigma(depth: np.ndarray) -> np.ndarray:
    """Axial noise std (m) of a Kinect-v1 at metric depth ``depth`` (m), any shape."""
    depth = np.asarray(depth, dtype=np.float64)
    return KINECT_SIGMA_BASE_M + KINECT_SIGMA_QUADRATIC_PER_M * (depth - KINECT_SIGMA_REFERENCE_M) ** 2


def _pair(value) -> np.ndarray | None:
    """``value`` as a float ``(2,)`` array (tuple, list or OmegaConf ListConfig), or None if it is not a pair."""
    if isinstance(value, (str, bytes)):
        return None
    try:
        pair = np.asarray(list(value), dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return pair if pair.shape == (2,) else None


class SensorNoise:
    """Degrade a perfect simulated RGB-D frame the way a Kinect-v1-like camera would.

    Args:
        depth_noise: add the axial noise of :func:`kinect_depth_sigma` and quantise the depth.
        depth_quantum_m: depth quantisation step (m); 0 = none.
        misregistration_px: ``(du, dv)`` shift (px, may be fractional) of the depth image relative
            to the RGB image: the depth reported at pixel ``(u, v)`` is the scene's depth at
            ``(u − du, v − dv)``.
        rgb_noise_std: std of Gaussian image noise (8-bit grey levels); 0 = none.
        depth_range_m: ``(near, far)`` working range (m); depth outside it is missing (NaN).
        edge_dropout_m: depth is missing where the depth within a pixel's 3×3 neighbourhood
            spans more than this (m); 0 = no edge dropouts.
        seed: seed of the noise stream (see :meth:`reset`).
    """

    def __init__(
        self,
        depth_noise: bool = True,
        depth_quantum_m: float = 0.001,
        misregistration_px: tuple[float, float] = (1.0, 0.0),
        rgb_noise_std: float = 3.0,
        depth_range_m: tuple[float, float] = (0.4, 4.5),
        edge_dropout_m: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.depth_noise = depth_noise
        self.depth_quantum_m = depth_quantum_m
        self.misregistration_px = misregistration_px
        self.rgb_noise_std = rgb_noise_std
        self.depth_range_m = depth_range_m
        self.edge_dropout_m = edge_dropout_m
        self.seed = seed
        self.rng_: np.random.Generator | None = None

    def _check(self) -> tuple[float, float, float, float]:
        shift = _pair(self.misregistration_px)
        if shift is None or not np.all(np.isfinite(shift)):
            raise ConfigError(f"misregistration_px must be a finite (du, dv) pair of pixels, got {self.misregistration_px!r}")
        near_far = _pair(self.depth_range_m)
        if near_far is None or not 0.0 <= near_far[0] < near_far[1]:
            raise ConfigError(f"depth_range_m must be (near, far) with 0 <= near < far (m), got {self.depth_range_m!r}")
        for name in ("depth_quantum_m", "rgb_noise_std", "edge_dropout_m"):
            value = getattr(self, name)
            if not isinstance(value, numbers.Real) or not np.isfinite(value) or value < 0:
                raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")
        return float(shift[0]), float(shift[1]), float(near_far[0]), float(near_far[1])

    def reset(self, key: int | None = None) -> None:
        """Restart the noise stream from ``seed`` (and ``key``, e.g. a per-configuration number)."""
        self.rng_ = np.random.default_rng(self.seed if key is None else [self.seed, int(key)])

    def apply(self, frame: CameraFrame) -> CameraFrame:
        """A new :class:`~lfud.robot.CameraFrame` with this sensor's imperfections (``frame`` is unchanged).

        ``rgb`` stays ``(H, W, 3)`` uint8, ``depth`` ``(H, W)`` float32 metres with NaN where missing;
        intrinsics, pose and time are copied as they are.
        """
        du, dv, near, far = self._check()
        rgb = np.asarray(frame.rgb)
        depth = np.asarray(frame.depth)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"frame.rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        if depth.shape != rgb.shape[:2]:
            raise ValueError(f"frame.depth must be (H, W) = {rgb.shape[:2]} like the RGB image, got {depth.shape}")
        if self.rng_ is None:
            self.reset()
        rng = self.rng_

        depth = depth.astype(np.float32)
        if du or dv:
            shift = np.array([[1.0, 0.0, du], [0.0, 1.0, dv]])
            # Whole-pixel shifts copy exactly (bilinear weights of 0 would still spread NaNs);
            # NaN border: pixels shifted in from outside the image have no depth.
            interpolation = cv2.INTER_NEAREST if float(du).is_integer() and float(dv).is_integer() else cv2.INTER_LINEAR
            depth = cv2.warpAffine(depth, shift, (depth.shape[1], depth.shape[0]), flags=interpolation,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
        missing = ~np.isfinite(depth) | (depth < near) | (depth > far)
        if self.edge_dropout_m > 0:
            filled = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
            kernel = np.ones((3, 3), np.uint8)
            spread = cv2.dilate(filled, kernel) - cv2.erode(filled, kernel)
            missing |= spread > self.edge_dropout_m
        if self.depth_noise:
            safe = np.where(missing, np.float32(near), depth)
            noisy = safe + rng.standard_normal(depth.shape, dtype=np.float32) * kinect_depth_sigma(safe).astype(np.float32)
            if self.depth_quantum_m > 0:
                noisy = np.round(noisy / self.depth_quantum_m) * self.depth_quantum_m
            depth = noisy.astype(np.float32)
        depth[missing] = np.nan

        if self.rgb_noise_std > 0:
            noisy_rgb = rgb.astype(np.float32) + rng.standard_normal(rgb.shape, dtype=np.float32) * np.float32(self.rgb_noise_std)
            rgb = np.clip(np.rint(noisy_rgb), 0, 255).astype(np.uint8)
        else:
            rgb = rgb.copy()
        return CameraFrame(rgb=rgb, depth=depth, intrinsics=np.array(frame.intrinsics, dtype=np.float64, copy=True),
                           pose=np.array(frame.pose, dtype=np.float64, copy=True), time=frame.time)
