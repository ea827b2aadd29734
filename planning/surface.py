"""The surface a scan's depth views agree on, for the planning scene: a truncated signed distance field.

A depth pixel of the D405 at scan range is a few millimetres off (``sim.depth_noise``: 2 % at 0.5 m, its spread
growing as the square of the range), and at an organ's silhouette a pixel can mix the organ's depth with the wood behind it
(a flying pixel). The union of a scan's points keeps all of that: a third of them lie 2-12 mm outside the wood,
and voxel spheres on them put the planning scene's surface centimetres in front of the true one, where the shears'
head must pass. Integrating the registered views into a TSDF (Open3D's ``VoxelBlockGrid``) averages each surface
voxel over every view that saw it and lets the views that looked through a stray pixel's voxel outvote it: the
surface extracted at the zero crossing lies within 1.5 mm of the wood for 95 % of its points.

``tsdf_surface(views, cfg, max_depth_m)``: that surface (N x 3, base_link), from the voxels at least ``min_views`` views updated.
``scan_surface(points, views, cfg, depth_range_m)``: it, plus the scan's own points that lie farther than ``keep_m`` from it and
that no view looked straight past (``seen_past``): what fewer views saw than the TSDF needs (a thin cane's edge, a
stretch at the side of the pattern), or depth noise behind the surface, inside the wood, is kept as measured.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from planning.config import ScanSurfaceConfig
from planning.scene import DepthView, seen_past


def _tensor(a: np.ndarray) -> o3d.core.Tensor:
    return o3d.core.Tensor.from_numpy(np.ascontiguousarray(a))


def _intrinsic(v: DepthView) -> o3d.core.Tensor:
    return _tensor(np.array([[v.fx, 0.0, v.cx], [0.0, v.fy, v.cy], [0.0, 0.0, 1.0]], float))


def tsdf_surface(views: Sequence[DepthView], cfg: ScanSurfaceConfig, max_depth_m: float) -> np.ndarray:
    """The zero crossing of the views' TSDF (``cfg``; depth beyond ``max_depth_m`` ignored) where at least
    ``cfg.min_views`` views updated it: (N, 3) base_link points, about one per surface voxel."""
    if not views:
        return np.zeros((0, 3))
    one = o3d.core.SizeVector([1])
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight"), attr_dtypes=(o3d.core.float32, o3d.core.float32), attr_channels=(one, one),
        voxel_size=cfg.voxel_m, block_resolution=8, block_count=2000)  # it grows as the views fill it
    for v in views:
        depth = o3d.t.geometry.Image(_tensor(np.nan_to_num(v.depth_m, nan=0.0).astype(np.float32)))
        K = _intrinsic(v)
        extrinsic = _tensor(np.linalg.inv(np.asarray(v.T_base_camera, float)))
        blocks = grid.compute_unique_block_coordinates(depth, K, extrinsic, 1.0, max_depth_m,
                                                       trunc_voxel_multiplier=cfg.trunc_voxels)
        grid.integrate(blocks, depth, K, extrinsic, 1.0, max_depth_m, trunc_voxel_multiplier=cfg.trunc_voxels)
    try:
        cloud = grid.extract_point_cloud(weight_threshold=cfg.min_views)
    except RuntimeError:  # Open3D raises on a grid with no zero crossing instead of returning an empty cloud
        return np.zeros((0, 3))
    if "positions" not in cloud.point:
        return np.zeros((0, 3))
    return cloud.point.positions.numpy().astype(float).reshape(-1, 3)


def scan_surface(points: np.ndarray, views: Sequence[DepthView], cfg: ScanSurfaceConfig,
                 depth_range_m: tuple[float, float]) -> np.ndarray:
    """The obstacle points of a scan (module docstring): with ``cfg.method`` ``points``, ``points`` as they are;
    with ``tsdf``, the views' TSDF surface and the points farther than ``cfg.keep_m`` from it that no view looked
    straight past (within ``depth_range_m``)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if cfg.method == "points" or not views:
        return pts
    surface = tsdf_surface(views, cfg, depth_range_m[1])
    if not len(surface):
        return pts
    far = cKDTree(surface).query(pts, distance_upper_bound=cfg.keep_m)[0] > cfg.keep_m
    unexplained = pts[far]
    unexplained = unexplained[seen_past(unexplained, views, depth_range_m[0], depth_range_m[1], cfg.past_margin_m,
                                       observed=False) == 0]
    return np.vstack([surface, unexplained])
