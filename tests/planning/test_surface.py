"""The scan's surface for the planning scene: the views' TSDF against noisy depth and a flying pixel."""

from __future__ import annotations

import numpy as np

from planning.config import ScanSurfaceConfig
from planning.scene import DepthView
from planning.surface import scan_surface, tsdf_surface

W, H, F = 160, 120, 150.0
WALL_Z = 0.25  # a wall this far in front of the cameras (base_link z), facing them


def _view(x: float, rng: np.random.Generator, sigma: float) -> DepthView:
    """A camera at (x, 0, 0) looking along +z at the wall, its depth with Gaussian noise."""
    T = np.eye(4)
    T[0, 3] = x
    depth = np.full((H, W), WALL_Z) + rng.normal(0.0, sigma, (H, W))
    return DepthView(depth.astype(np.float32), F, F, W / 2.0, H / 2.0, T)


def _points(views: list[DepthView]) -> np.ndarray:
    """Every pixel of every view back-projected (base_link): the scan's raw cloud."""
    out = []
    v_, u_ = np.mgrid[0:H, 0:W]
    for v in views:
        z = v.depth_m.astype(float)
        c = np.column_stack([((u_ + 0.5 - v.cx) / v.fx * z).ravel(), ((v_ + 0.5 - v.cy) / v.fy * z).ravel(), z.ravel()])
        c = c[c[:, 2] > 0]
        out.append(c @ v.T_base_camera[:3, :3].T + v.T_base_camera[:3, 3])
    return np.vstack(out)


def test_the_tsdf_surface_averages_the_views_depth_noise():
    rng = np.random.default_rng(0)
    views = [_view(x, rng, 0.003) for x in (-0.02, -0.01, 0.0, 0.01, 0.02, 0.03)]
    raw = _points(views)
    surface = tsdf_surface(views, ScanSurfaceConfig(), max_depth_m=0.5)
    assert len(surface) > 1000
    raw_err = np.abs(raw[:, 2] - WALL_Z)
    err = np.abs(surface[:, 2] - WALL_Z)
    assert np.percentile(raw_err, 95) > 0.005  # 3 mm noise: the raw cloud spreads 6 mm either side
    assert abs(np.median(surface[:, 2] - WALL_Z)) < 0.0005  # no bias
    assert np.percentile(err, 95) < 0.5 * np.percentile(raw_err, 95)  # six views: the noise over about sqrt(6)


def test_a_flying_pixel_the_other_views_see_past_leaves_the_scene_and_what_one_view_alone_saw_stays():
    rng = np.random.default_rng(1)
    views = [_view(x, rng, 0.001) for x in (-0.02, -0.01, 0.0, 0.01, 0.02)]
    # view 2 sees a patch 3 cm in front of the wall (a flying pixel's depth); the others see the wall behind it
    views[2].depth_m[60:63, 80:83] = WALL_Z - 0.03
    # view 0 sees a twig at its left edge, outside every other view's image: too few views for the TSDF
    views[0].depth_m[50:53, 0:3] = 0.2
    raw = _points(views)
    phantom = raw[(raw[:, 2] < WALL_Z - 0.02) & (raw[:, 0] > -0.05)]
    lone = raw[(raw[:, 2] < WALL_Z - 0.02) & (raw[:, 0] < -0.1)]
    assert len(phantom) == 9 and len(lone) == 9
    out = scan_surface(raw, views, ScanSurfaceConfig(), depth_range_m=(0.07, 0.5))
    assert np.min(np.linalg.norm(out[:, None, :] - phantom[None, :, :], axis=2)) > 0.01
    assert all(np.min(np.linalg.norm(out - p, axis=1)) < 1e-9 for p in lone)
    # the wall itself is there, where the phantom hid it from view 2
    near = out[np.linalg.norm(out[:, :2] - phantom[0, :2], axis=1) < 0.005]
    assert len(near) and np.all(np.abs(near[:, 2] - WALL_Z) < 0.003)


def test_points_method_keeps_the_scan_as_measured():
    rng = np.random.default_rng(2)
    views = [_view(x, rng, 0.003) for x in (0.0, 0.01)]
    raw = _points(views)
    out = scan_surface(raw, views, ScanSurfaceConfig(method="points"), depth_range_m=(0.07, 0.5))
    assert np.array_equal(out, raw)
