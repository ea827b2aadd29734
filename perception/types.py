"""Perception data types shared by the camera, the segmenters and fusion."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Organ classes, in the order of the class ids used in masks (0 is background).
ORGAN_CLASSES: tuple[str, ...] = ("cordon", "arm", "spur", "cane", "node")
CLASS_IDS: dict[str, int] = {name: i + 1 for i, name in enumerate(ORGAN_CLASSES)}
# The colour (RGB, 0-255) each class is drawn in wherever masks are shown to a person (the recorder, seg infer).
CLASS_COLOURS: dict[str, tuple[int, int, int]] = {"cordon": (120, 80, 170), "arm": (60, 170, 60), "spur": (220, 40, 40),
                                                  "cane": (255, 150, 30), "node": (80, 200, 230)}


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a colour-aligned depth camera (pixels)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"intrinsics.{name}: expected a positive integer, got {v!r}")
        for name in ("fx", "fy", "cx", "cy"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"intrinsics.{name}: must be finite, got {v!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"intrinsics: focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(N, 2)`` (u right, v down; pixel centres at integers, OpenCV) of points ``(N, 3)`` in
        ``camera_color_optical_frame``, and which of them lie in front of the camera (z > 0). A point at or behind the
        camera's plane has no pixel (NaN): the pinhole would mirror it into the image."""
        p = np.asarray(points_camera, float).reshape(-1, 3)
        front = p[:, 2] > 0.0
        z = np.where(front, p[:, 2], np.nan)
        uv = np.column_stack([self.fx * p[:, 0] / z + self.cx, self.fy * p[:, 1] / z + self.cy])
        return uv, front

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> CameraIntrinsics:
        fx = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        return cls(width, height, float(fx), float(fx), (width - 1) / 2.0, (height - 1) / 2.0)


@dataclass
class RGBDFrame:
    """One colour + aligned depth frame.

    ``rgb``: (H, W, 3) uint8; ``depth_m``: (H, W) float32 metres, 0 where there is no depth;
    ``T_base_camera``: pose of ``camera_color_optical_frame`` in ``base_link`` when the frame was taken
    (z forward, x right, y down); ``stamp``: robot time (s). ``extras`` carries what a source adds beyond
    the sensor (the simulator puts the true class and instance ids there for the oracle segmenter).
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    T_base_camera: np.ndarray
    stamp: float
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.rgb.shape != (h, w, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(f"frame.rgb: expected uint8 ({h}, {w}, 3), got {self.rgb.dtype} {self.rgb.shape}")
        if self.depth_m.shape != (h, w):
            raise ValueError(f"frame.depth_m: expected ({h}, {w}), got {self.depth_m.shape}")
        T = np.asarray(self.T_base_camera, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError("frame.T_base_camera: expected a finite 4x4 transform")
        self.T_base_camera = T

    @property
    def K(self) -> np.ndarray:
        return self.intrinsics.K

    def project(self, points_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates in this frame's image of points ``(N, 3)`` in ``base_link``, and which lie in front of
        the camera (``CameraIntrinsics.project``, after ``T_base_camera``'s inverse)."""
        T = self.T_base_camera
        p_cam = (np.asarray(points_base, float).reshape(-1, 3) - T[:3, 3]) @ T[:3, :3]
        return self.intrinsics.project(p_cam)


@dataclass
class Instance:
    """One segmented instance: organ class, boolean mask (H, W), confidence score, per-frame id."""

    class_name: str
    mask: np.ndarray
    score: float
    id: int

    def __post_init__(self) -> None:
        if self.class_name not in CLASS_IDS:
            raise ValueError(f"instance.class_name: {self.class_name!r} is not one of {ORGAN_CLASSES}")
