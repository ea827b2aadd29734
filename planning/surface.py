"""The surface a scan's depth views agree on, for the planning scene: a truncated signed distance field.

A depth pixel of the D405 at scan range is a few millimetres off (``sim.depth_noise``: 2 % at 0.5 m, its spread
growing as the square of the range), and at an organ's silhouette a pixel can mix the organ's depth with the wood behind it
(a flying pixel). The union of a scan's points keeps all of that, and voxel spheres on them put the planning
scene's surface up to centimetres in front of the true one, where the shears' head must pass. Integrating the
registered views into a TSDF (Open3D's ``VoxelBlockGrid``) averages each surface voxel over every view that saw it
and lets the views that looked through a stray pixel's voxel outvote it (``bench.diagnostics.scan_filter`` counts
the scene's voxels off the wood with the raw points, the filtered ones and this surface).

``tsdf_surface(views, cfg, max_depth_m)``: that surface (N x 3, base_link), from the voxels at least ``min_views`` views updated.
``scan_surface(points, views, cfg, depth_range_m, free_views)``: it, plus the scan's own points that lie farther than
``keep_m`` from it and that no view looked straight past (``seen_past``): what fewer views saw than the TSDF needs (a
thin cane's edge, a stretch at the side of the pattern), or depth noise behind the surface, inside the wood, is kept as
measured. With ``method: points``, the scan's points but those ``free_views`` views looked straight past.

Observers (for diagnosis: ``bench.diagnostics.scan_filter``): ``observing_scan_surface(observer)`` registers, round a
``with`` block, a callable that every ``scan_surface`` calls as ``observer(points, views, depth_range_m, out)``: its
arguments and the obstacle points it returns. It must not change them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from core.observers import Observers
from planning.config import ScanSurfaceConfig
from planning.scene import DepthView, seen_past

ScanSurfaceObserver = Callable[[np.ndarray, Sequence[DepthView], tuple[float, float], np.ndarray], None]
_observers: Observers[ScanSurfaceObserver] = Observers()
observing_scan_surface = _observers.observing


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
                 depth_range_m: tuple[float, float], free_views: int = 0, free_margin_m: float = 0.005) -> np.ndarray:
    """The obstacle points of a scan (module docstring), the views' depth read within ``depth_range_m``: with
    ``cfg.method`` ``tsdf``, the views' TSDF surface and the points farther than ``cfg.keep_m`` from it that no view
    looked straight past; with ``points`` (or no surface), ``points`` but those ``free_views`` views (0: none) looked
    straight past by ``free_margin_m`` (``mission.fused_free_views``: mixed pixels and depth noise; the TSDF's check
    of the points it leaves is stricter)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    surface = tsdf_surface(views, cfg, depth_range_m[1]) if cfg.method == "tsdf" and views else np.zeros((0, 3))
    if len(surface):
        far = cKDTree(surface).query(pts, distance_upper_bound=cfg.keep_m)[0] > cfg.keep_m
        unexplained = pts[far]
        past = seen_past(unexplained, views, depth_range_m[0], depth_range_m[1], cfg.past_margin_m, observed=False)
        out = np.vstack([surface, unexplained[past == 0]])
    elif free_views and views:
        out = pts[seen_past(pts, views, depth_range_m[0], depth_range_m[1], free_margin_m) < free_views]
    else:
        out = pts
    if _observers:
        _observers.notify(pts, views, depth_range_m, out)
    return out
