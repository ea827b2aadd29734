"""Writing rendered frames and the vine's truth to disk (PNG + JSON)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image

from perception.types import CLASS_IDS, CameraIntrinsics
from sim_hw.vine import RegionTruth, Vine


def save_rgb(path: Path, rgb: np.ndarray) -> None:
    Image.fromarray(rgb).save(path)


def save_depth_mm(path: Path, depth_m: np.ndarray) -> None:
    """16-bit PNG of depth in millimetres (0 = no depth)."""
    mm = np.clip(np.round(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    Image.fromarray(mm).save(path)


def load_depth_mm(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path), dtype=np.float32) / 1000.0


def save_ids(path: Path, ids: np.ndarray) -> None:
    dtype = np.uint8 if ids.max(initial=0) < 256 and ids.dtype == np.uint8 else np.uint16
    Image.fromarray(ids.astype(dtype)).save(path)


def vine_to_json(vine: Vine, regions: list[RegionTruth]) -> dict:
    organs = []
    for o in sorted(vine.organs.values(), key=lambda o: o.id):
        organs.append({
            "id": o.id,
            "class": o.kind,
            "class_id": CLASS_IDS[o.kind],
            "parent": o.parent,
            "parent_s_m": round(o.parent_s, 5),
            "points_m": np.round(o.points, 5).tolist(),
            "radius_mm": np.round(o.radii * 1000.0, 3).tolist(),
            "length_m": round(o.length, 5),
        })
    s = vine.structures
    return {
        "name": vine.name,
        "seed": vine.seed,
        "frame": "world: x along the row, y away from the robot, z up, ground at z = 0",
        "structures": {"wire_height_m": s.wire_height, "wire_radius_m": s.wire_radius, "wire_x_m": list(s.wire_x),
                       "post_x_m": list(s.post_x)},
        "organs": organs,
        "regions": [r.to_json() for r in regions],
    }


def camera_json(intrinsics: CameraIntrinsics, T_world_camera: np.ndarray) -> dict:
    return {
        "width": intrinsics.width, "height": intrinsics.height,
        "K": np.round(intrinsics.K, 6).tolist(),
        "T_world_camera": np.round(T_world_camera, 6).tolist(),
        "depth_png": "uint16 millimetres, 0 = no depth",
        "class_ids": {name: i for name, i in CLASS_IDS.items()} | {"background": 0},
    }


def write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=1))
