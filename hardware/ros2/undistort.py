"""The camera's lens distortion taken out of its images, so that perception sees the pinhole camera it assumes.

realsense2_camera publishes the D405's colour (and the depth aligned to it) with the lens' distortion in
``camera_info.d`` (``plumb_bob``: k1, k2, p1, p2, k3; ``rational_polynomial``: k1..k6 too); the images are not
rectified by it. ``Undistortion`` resamples an image onto the distortion-free image with the same K: each output
pixel's ray, distorted by the model (OpenCV's, which ROS's camera_info follows), falls somewhere in the input image,
which is read there, bilinearly for colour and at the nearest pixel for depth and labels (depth must not be blended
across an edge). Pixels whose ray falls outside the input read 0 (no colour, no depth)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import map_coordinates

from perception.types import CameraIntrinsics

MODELS = {"plumb_bob": 5, "rational_polynomial": 8}  # the coefficients each model reads (more are ignored)


def distort(x: np.ndarray, y: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates (x, y) of rays, distorted by the coefficients ``d`` (k1, k2, p1, p2, k3[, k4, k5,
    k6]; missing ones are 0)."""
    k = np.zeros(8)
    k[:min(8, len(d))] = d[:8]
    k1, k2, p1, p2, k3, k4, k5, k6 = k
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


@dataclass(frozen=True, eq=False)
class Undistortion:
    """Where each pixel of the undistorted image reads the distorted one (built once per camera info)."""

    intrinsics: CameraIntrinsics
    coefficients: np.ndarray
    rows: np.ndarray = field(repr=False)
    cols: np.ndarray = field(repr=False)

    @classmethod
    def of(cls, K: CameraIntrinsics, model: str, d) -> Undistortion | None:
        """The undistortion for camera info ``K`` with ``model`` and coefficients ``d``; None when there is nothing
        to undo (every coefficient 0, or none). ValueError naming the model it cannot read."""
        coeffs = np.asarray(list(d), float)
        if coeffs.size == 0 or not np.any(coeffs):
            return None
        if model not in MODELS:
            raise ValueError(f"distortion model {model!r} with non-zero coefficients: expected one of {', '.join(MODELS)}")
        if not np.all(np.isfinite(coeffs)):
            raise ValueError("distortion coefficients must be finite")
        coeffs = coeffs[:MODELS[model]]
        v, u = np.mgrid[0:K.height, 0:K.width].astype(float)
        xd, yd = distort((u - K.cx) / K.fx, (v - K.cy) / K.fy, coeffs)
        return cls(K, coeffs, yd * K.fy + K.cy, xd * K.fx + K.cx)

    def _sample(self, img: np.ndarray, order: int) -> np.ndarray:
        coords = np.stack([self.rows, self.cols])
        if img.ndim == 2:
            out = map_coordinates(img, coords, order=order, mode="constant", cval=0)
        else:
            out = np.stack([map_coordinates(img[..., c], coords, order=order, mode="constant", cval=0)
                            for c in range(img.shape[2])], axis=-1)
        return out.astype(img.dtype, copy=False)

    def color(self, rgb: np.ndarray) -> np.ndarray:
        """The colour image undistorted (bilinear)."""
        return self._sample(rgb.astype(np.float32), 1).round().clip(0, 255).astype(rgb.dtype)

    def nearest(self, img: np.ndarray) -> np.ndarray:
        """A depth or label image undistorted (the nearest pixel: no value blended across an edge)."""
        return self._sample(img, 0)
