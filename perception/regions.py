"""Pruning-region detection from detect-pose frames: keep spur and arm instances (and canes that grow
straight from the cordon), lift them to 3D targets in base_link, merge duplicates across frames."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from perception.types import Instance, RGBDFrame

REGION_CLASSES = ("spur", "arm")


@dataclass
class RegionTarget:
    """A detected pruning region: ``origin`` where it leaves the cordon, ``target`` the point to scan
    (a little above the origin), both in base_link (m)."""

    id: int
    class_name: str
    origin: np.ndarray
    target: np.ndarray
    score: float
    frames: list[int] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"id": self.id, "class": self.class_name, "origin_m": [round(float(v), 4) for v in self.origin],
                "target_m": [round(float(v), 4) for v in self.target], "score": round(self.score, 3),
                "frames": self.frames}


def _backproject(frame: RGBDFrame, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    z = frame.depth_m[rows, cols].astype(float)
    ok = np.isfinite(z) & (z > 0)
    rows, cols, z = rows[ok], cols[ok], z[ok]
    K = frame.intrinsics
    pc = np.column_stack([(cols - K.cx) * z / K.fx, (rows - K.cy) * z / K.fy, z])
    T = frame.T_base_camera
    return pc @ T[:3, :3].T + T[:3, 3]


def frame_points(frame: RGBDFrame, stride: int = 2) -> np.ndarray:
    """Every valid depth pixel of a frame (every ``stride``-th row and column) in base_link."""
    rows, cols = np.mgrid[0:frame.depth_m.shape[0]:stride, 0:frame.depth_m.shape[1]:stride]
    return _backproject(frame, rows.ravel(), cols.ravel())


def region_candidates(frame: RGBDFrame, instances: list[Instance], frame_index: int = 0,
                      min_pixels: int = 30, cordon_touch_px: int = 4, above_m: float = 0.05) -> list[RegionTarget]:
    """Region targets seen in one frame. A spur or arm instance is a region; so is a cane whose mask
    touches the cordon mask (a new cane growing from the cordon). The origin is the median 3D point of the
    instance pixels next to the cordon (or its lowest pixels when no cordon is seen)."""
    cordon = np.zeros(frame.depth_m.shape, bool)
    for inst in instances:
        if inst.class_name == "cordon":
            cordon |= inst.mask
    near_cordon = ndimage.binary_dilation(cordon, iterations=cordon_touch_px) if cordon.any() else cordon
    out: list[RegionTarget] = []
    for inst in instances:
        if inst.mask.sum() < min_pixels:
            continue
        touching = inst.mask & near_cordon
        if inst.class_name == "cane" and touching.sum() < 3:
            continue
        if inst.class_name not in REGION_CLASSES and inst.class_name != "cane":
            continue
        rows, cols = np.nonzero(touching if touching.sum() >= 3 else inst.mask)
        if touching.sum() < 3:  # no cordon contact seen: the lowest fifth of the instance
            cut = np.percentile(rows, 80)
            keep = rows >= cut
            rows, cols = rows[keep], cols[keep]
        pts = _backproject(frame, rows, cols)
        if len(pts) < 3:
            continue
        origin = np.median(pts, axis=0)
        out.append(RegionTarget(-1, inst.class_name, origin, origin + np.array([0.0, 0.0, above_m]), inst.score,
                                [frame_index]))
    return out


def merge_region_candidates(cands: list[RegionTarget], merge_distance_m: float = 0.04,
                            reference: np.ndarray | None = None) -> list[RegionTarget]:
    """Merge candidates closer than ``merge_distance_m`` (the same region seen twice, or a spur and the
    arm under it), keeping the higher score's class; number them nearest first from ``reference``."""
    ranked = sorted(cands, key=lambda c: -c.score)
    kept: list[RegionTarget] = []
    for c in ranked:
        for k in kept:
            if np.linalg.norm(k.origin - c.origin) < merge_distance_m:
                k.frames = sorted(set(k.frames + c.frames))
                break
        else:
            kept.append(RegionTarget(-1, c.class_name, c.origin.copy(), c.target.copy(), c.score, list(c.frames)))
    ref = np.zeros(3) if reference is None else np.asarray(reference, float)
    kept.sort(key=lambda r: float(np.linalg.norm(r.origin - ref)))
    for i, r in enumerate(kept):
        r.id = i + 1
    return kept
