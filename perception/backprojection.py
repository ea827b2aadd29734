"""Back-projection of a processed view into an Open3D tensor point cloud in ``base_link``.

A pixel ``(u, v)`` with depth ``z`` (pixel centres at integer coordinates, OpenCV convention) is the point
``z * ((u - cx) / fx, (v - cy) / fy, 1)`` in ``camera_color_optical_frame``; ``T_base_camera`` (hand-eye
calibration composed with the arm's forward kinematics at capture time) takes it to ``base_link``.

Every point carries the attributes fusion needs downstream (tensor attributes survive selection):

- ``class`` (UInt8, ``perception.types.CLASS_IDS``), ``score`` (Float32, segmenter confidence),
- ``instance`` (Int32, per-view instance index, -1 without instance evidence), ``view`` (Int32, view index),
- ``pixel`` (Int32, flat source pixel ``v * width + u``: provenance, so that a point can be traced to its frame).
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from perception.view_processing import ProcessedView

ATTRIBUTES: dict[str, type] = {"class": np.uint8, "score": np.float32, "instance": np.int32, "view": np.int32,
                               "pixel": np.int32}


def pixels_to_camera(pixels: np.ndarray, depth_m: np.ndarray, width: int, fx: float, fy: float, cx: float,
                     cy: float) -> np.ndarray:
    """(M, 3) points in the optical frame of flat pixel indices with their depths."""
    u = (pixels % width).astype(np.float32)
    v = (pixels // width).astype(np.float32)
    z = depth_m.astype(np.float32)
    return np.column_stack([(u - np.float32(cx)) * z / np.float32(fx), (v - np.float32(cy)) * z / np.float32(fy), z])


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (N, 3) mapped by the 4x4 transform T, in the points' dtype."""
    Rt = np.ascontiguousarray(T[:3, :3].T, dtype=points.dtype)  # a transposed view takes numpy's slow path (x3)
    t = T[:3, 3].astype(points.dtype)
    return points @ Rt + t


def make_cloud(positions: np.ndarray, **attributes: np.ndarray) -> o3d.t.geometry.PointCloud:
    """A tensor point cloud with float32 positions and the given per-point attributes (1-D arrays)."""
    pos = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor.from_numpy(pos))
    for name, values in attributes.items():
        dtype = ATTRIBUTES.get(name, values.dtype)
        arr = np.ascontiguousarray(values, dtype=dtype).reshape(-1)
        if arr.shape[0] != pos.shape[0]:
            raise ValueError(f"attribute {name!r}: {arr.shape[0]} values for {pos.shape[0]} points")
        pcd.point[name] = o3d.core.Tensor.from_numpy(arr)
    return pcd


def empty_cloud() -> o3d.t.geometry.PointCloud:
    """A cloud with no points but every fusion attribute (so that concatenation and selection keep working)."""
    return make_cloud(np.zeros((0, 3), np.float32), **{k: np.zeros(0, t) for k, t in ATTRIBUTES.items()})


def backproject(view: ProcessedView, T_base_camera: np.ndarray | None = None) -> o3d.t.geometry.PointCloud:
    """The view's points in ``base_link`` with their attributes (see the module docstring).

    ``T_base_camera`` defaults to the pose recorded with the frame (the arm's forward kinematics).
    """
    K = view.frame.intrinsics
    T = view.frame.T_base_camera if T_base_camera is None else np.asarray(T_base_camera, float)
    if len(view) == 0:
        return empty_cloud()
    p_cam = pixels_to_camera(view.pixels, view.depth_m, K.width, K.fx, K.fy, K.cx, K.cy)
    return make_cloud(transform_points(T, p_cam), **{
        "class": view.class_id, "score": view.score, "instance": view.instance,
        "view": np.full(len(view), view.index, np.int32), "pixel": view.pixels,
    })


def cloud_arrays(pcd: o3d.t.geometry.PointCloud) -> dict[str, np.ndarray]:
    """Positions and fusion attributes of a cloud as numpy arrays (views of the tensors, not copies)."""
    out = {"positions": pcd.point.positions.numpy()}
    for name in ATTRIBUTES:
        if name in pcd.point:
            out[name] = pcd.point[name].numpy()
    return out
