"""Measurements (vigour estimators, eq. 4.1 / 4.2 / 4.4) and the plant graph builder on synthetic clouds."""

from __future__ import annotations

import numpy as np
import pytest

from perception.clustering import UNASSIGNED
from perception.fusion import FusedInstance, FusionResult, VineCloud
from perception.measurements import (
    MaskViews,
    kept_surface_points,
    leave_s,
    location,
    mask_widths,
    organ_surface_points,
    removed_surface_points,
    spacing,
    taper_slope,
    verticality,
    verticality_chord,
    vigour_baseline,
    vigour_mask_width,
    vigour_silhouette,
)
from perception.plant_graph import build_plant_graph, choose_parent, fit_axis, points_gap
from perception.plant_types import Organ, PlantGraph, PlantGraphError
from perception.polyline import arc_lengths, closest, length
from perception.registration import RegistrationReport, ViewRegistration
from perception.rules_config import AssessmentConfig, PlantGraphConfig, VigourConfig
from perception.types import CLASS_IDS, CameraIntrinsics, Instance, RGBDFrame

K = CameraIntrinsics.from_hfov(848, 480, 87.0)


def look_at(eye, target, roll_deg: float = 0.0) -> np.ndarray:
    """T_base_camera of an optical frame at ``eye`` looking at ``target`` (z forward, x right, y down), rolled
    about its optical axis by ``roll_deg``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return T


def ray_cast_cylinder(T: np.ndarray, centre_xy, radius: float, z_range, depth_sigma: float = 0.0, erode_px: int = 1,
                      rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Points (base_link) and the hit mask of a vertical cylinder seen by the camera T (pixel-exact), the mask
    eroded by ``erode_px`` as fusion does, depth noise along the rays."""
    rng = rng or np.random.default_rng(0)
    v, u = np.mgrid[0:K.height, 0:K.width]
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], axis=-1)
    d = d_cam @ T[:3, :3].T
    o = T[:3, 3]
    c = np.asarray(centre_xy, float)
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = 2 * ((o[0] - c[0]) * d[..., 0] + (o[1] - c[1]) * d[..., 1])
    cc = (o[0] - c[0]) ** 2 + (o[1] - c[1]) ** 2 - radius**2
    disc = b * b - 4 * a * cc
    hit = disc >= 0
    t = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.nan)
    p = o + t[..., None] * d
    hit &= (p[..., 2] >= z_range[0]) & (p[..., 2] <= z_range[1])
    mask = hit.copy()
    kept = hit.copy()
    for _ in range(erode_px):
        kept = kept & np.roll(kept, 1, 1) & np.roll(kept, -1, 1) & np.roll(kept, 1, 0) & np.roll(kept, -1, 0)
    z = t[kept] + rng.normal(0.0, depth_sigma, int(kept.sum()))  # depth along the optical axis ~ t (d_cam z = 1)
    pts = o + z[:, None] * d[kept]
    return pts, mask


def cane_organ(points: np.ndarray, centre_xy, z0: float, z1: float, views: np.ndarray) -> Organ:
    axis = np.array([[centre_xy[0], centre_xy[1], z] for z in np.linspace(z0, z1, 21)])
    return Organ(5, "cane", axis, np.full(21, np.nan), points=points, point_views=views)


# ---------------------------------------------------------------------------------------------- vigour
@pytest.mark.parametrize("sigma", [0.0, 0.0036])
def test_silhouette_vigour_is_accurate_and_ignores_depth_noise(sigma):
    rng = np.random.default_rng(3)
    centre, r = (0.40, 0.0), 0.005
    # 12 views around the cane, slightly rolled: the pixel grid falls differently on the silhouette row by row.
    cams = {k: look_at([0.10, rng.uniform(-0.05, 0.05), rng.uniform(0.48, 0.52)], [0.40, 0.0, 0.50],
                       rng.uniform(-6.0, 6.0)) for k in range(12)}
    pts, views = [], []
    for k, T in cams.items():
        p, _ = ray_cast_cylinder(T, centre, r, (0.47, 0.53), sigma, rng=rng)
        keep = rng.uniform(size=len(p)) < 0.08  # fusion keeps one point per voxel, from any view
        pts.append(p[keep])
        views.append(np.full(int(keep.sum()), k))
    cane = cane_organ(np.vstack(pts), centre, 0.46, 0.54, np.concatenate(views))
    g = PlantGraph({}, view=np.array([1.0, 0.0, 0.0]), cameras=cams, focal_px=K.fx)
    d = vigour_silhouette(cane, g, VigourConfig(), 0.015, 0.075)
    assert d == pytest.approx(2 * r, abs=0.5e-3)


def test_baseline_vigour_follows_the_thesis_segments_and_drops_outliers():
    rng = np.random.default_rng(1)
    t = rng.uniform(0.0, 0.06, 4000)
    phi = rng.uniform(-np.pi / 2, np.pi / 2, 4000)  # the front half, seen from -x
    r = 0.006
    pts = np.column_stack([0.40 - r * np.cos(phi), r * np.sin(phi), 0.46 + t])
    cane = cane_organ(pts, (0.40, 0.0), 0.45, 0.55, np.zeros(len(pts), int))
    g = PlantGraph({}, row=np.array([0.0, 1.0, 0.0]))
    clean = vigour_baseline(cane, g, VigourConfig(), 0.01, 0.08)
    assert clean == pytest.approx(2 * r, rel=0.05)
    spikes = np.array([[0.40, 0.05, 0.50], [0.40, -0.05, 0.5005]])  # one segment 10 cm wide: an outlier
    cane.points = np.vstack([pts, spikes])
    cane.point_views = np.zeros(len(cane.points), int)
    cfg = VigourConfig(surface_tolerance_m=0.1)
    assert vigour_baseline(cane, g, cfg, 0.01, 0.08) == pytest.approx(clean, abs=0.5e-3)


def frame_with(mask: np.ndarray, T: np.ndarray, depth: np.ndarray | None = None) -> RGBDFrame:
    depth = np.zeros((K.height, K.width), np.float32) if depth is None else depth.astype(np.float32)
    return RGBDFrame(np.zeros((K.height, K.width, 3), np.uint8), depth, K, T, 0.0)


def grow(mask: np.ndarray, k: int) -> np.ndarray:
    m = mask.copy()
    for _ in range(abs(k)):
        nb = np.roll(m, 1, 1), np.roll(m, -1, 1), np.roll(m, 1, 0), np.roll(m, -1, 0)
        m = (m | nb[0] | nb[1] | nb[2] | nb[3]) if k > 0 else (m & nb[0] & nb[1] & nb[2] & nb[3])
    return m


def test_mask_width_vigour_is_median_over_views_of_width_times_depth():
    centre, r = (0.40, 0.02), 0.0045
    cams = [look_at([0.12, 0.02 + 0.03 * np.sin(k), 0.52], [0.40, 0.02, 0.50]) for k in range(9)]
    frames, instances = [], []
    for k, T in enumerate(cams):
        _, mask = ray_cast_cylinder(T, centre, r, (0.44, 0.56), erode_px=0)
        noisy = grow(mask, [-2, -1, 0, 1, 2, 1, -1, 0, 2][k])  # the segmenter's boundary error of each view
        frames.append(frame_with(noisy, T))
        instances.append([Instance("cane", noisy, 0.9, 1), Instance("node", np.zeros_like(mask), 0.9, 2)])
    cane = cane_organ(np.zeros((0, 3)), centre, 0.45, 0.55, np.zeros(0, int))
    views = MaskViews.of_scan(frames, instances)
    per_view = mask_widths(cane, views, 0.01, 0.08)
    assert len(per_view) == 9 and max(per_view) - min(per_view) > 1e-3  # +-2 px of boundary error is +-1.3 mm
    assert vigour_mask_width(cane, views, VigourConfig(), 0.01, 0.08) == pytest.approx(2 * r, abs=0.35e-3)
    # A view whose mask is another cane's (no coverage of the axis) is not used.
    instances[0] = [Instance("cane", np.roll(instances[0][0].mask, 200, axis=1), 0.9, 1)]
    assert len(mask_widths(cane, MaskViews.of_scan(frames, instances), 0.01, 0.08)) == 8
    with pytest.raises(ValueError, match="frames but"):
        MaskViews.of_scan(frames, instances[:3])


def test_mask_width_reads_the_mask_only_where_the_canes_own_points_are():
    """A cane hidden behind a thicker one over most of its vigour window: its axis bridges the hidden stretch,
    where the mask on it is the occluder's (the per-view mask covering most of the axis samples); only the
    samples where the cane's own cloud points lie measure the cane."""
    centre, r, r_front = (0.40, 0.02), 0.0045, 0.010
    hidden = (0.478, 0.53)
    cams = [look_at([0.12, 0.02 + 0.03 * np.sin(k), 0.52], [0.40, 0.02, 0.50]) for k in range(6)]
    frames, instances, pts = [], [], []
    for T in cams:
        p, mask = ray_cast_cylinder(T, centre, r, (0.44, 0.60), erode_px=0)
        _, front = ray_cast_cylinder(T, centre, r_front, hidden, erode_px=0)  # drawn over the cane: it hides it
        frames.append(frame_with(mask & ~front, T))
        instances.append([Instance("cane", mask & ~front, 0.9, 1), Instance("cane", front, 0.9, 2)])
        pts.append(p[(p[:, 2] < hidden[0]) | (p[:, 2] > hidden[1])])
    pts = np.vstack(pts)[::5]
    cane = cane_organ(pts, centre, 0.45, 0.60, np.zeros(len(pts), int))
    views = MaskViews.of_scan(frames, instances)
    blind = mask_widths(cane, views, 0.01, 0.08)
    seen = mask_widths(cane, views, 0.01, 0.08, seen_gap_m=0.004)
    assert len(blind) == 6 and np.median(blind) == pytest.approx(2 * r_front, abs=0.6e-3)  # the occluder's width
    assert len(seen) == 6 and np.median(seen) == pytest.approx(2 * r, abs=0.5e-3)
    assert vigour_mask_width(cane, views, VigourConfig(), 0.01, 0.08) == pytest.approx(2 * r, abs=0.5e-3)
    assert vigour_mask_width(cane, views, VigourConfig(seen_gap_m=0.0), 0.01, 0.08) == pytest.approx(2 * r_front,
                                                                                                     abs=0.6e-3)
    # A hand-built organ without points: every sample is read.
    bare = cane_organ(np.zeros((0, 3)), centre, 0.45, 0.60, np.zeros(0, int))
    assert mask_widths(bare, views, 0.01, 0.08, seen_gap_m=0.004) == pytest.approx(blind)


def _depth_of(T: np.ndarray, pts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    depth = np.full(mask.shape, np.inf)
    depth[mask] = ((pts - T[:3, 3]) @ T[:3, :3])[:, 2]
    return depth


def test_mask_width_leaves_out_views_where_a_cane_in_front_covers_the_axis():
    """A thicker cane 10 cm in front hides the vigour window in the views from one side only: in those views the
    class mask covering the projected axis is the front cane's; its depth there says so."""
    centre, r, r_front = (0.40, 0.02), 0.0045, 0.010
    cams = [look_at([0.12, 0.02 + 0.015 * (k - 3), 0.52], [0.40, 0.02, 0.50]) for k in range(7)]
    frames, instances, pts = [], [], []
    for T in cams:
        p, mask = ray_cast_cylinder(T, centre, r, (0.44, 0.60), erode_px=0)
        pf, front = ray_cast_cylinder(T, (0.30, 0.03), r_front, (0.47, 0.53), erode_px=0)
        depth = np.minimum(_depth_of(T, p, mask), _depth_of(T, pf, front))
        depth[~np.isfinite(depth)] = 0.0
        frames.append(frame_with(mask & ~front, T, depth))
        instances.append([Instance("cane", mask & ~front, 0.9, 1), Instance("cane", front, 0.9, 2)])
        keep = np.ones(len(p), bool)
        keep[np.flatnonzero(front[mask])] = False  # the cane's points the front cane hides in this view
        pts.append(p[keep])
    pts = np.vstack(pts)[::5]
    cane = cane_organ(pts, centre, 0.45, 0.60, np.zeros(len(pts), int))
    views = MaskViews.of_scan(frames, instances)
    blind = mask_widths(cane, views, 0.01, 0.08, depth_edge_m=0.015, seen_gap_m=0.004)
    assert max(blind) > 2 * r_front  # some views read the front cane (scaled by the hidden cane's depth: wider)
    checked = mask_widths(cane, views, 0.01, 0.08, occluder_px=2.0, depth_edge_m=0.015, seen_gap_m=0.004)
    assert 2 <= len(checked) < len(blind) and max(checked) == pytest.approx(2 * r, abs=0.5e-3)
    assert vigour_mask_width(cane, views, VigourConfig(), 0.01, 0.08) == pytest.approx(2 * r, abs=0.5e-3)


@pytest.mark.parametrize("sigma", [0.0, 0.0036])
def test_mask_width_takes_the_canes_edges_from_the_depth_image_where_the_mask_is_off(sigma):
    rng = np.random.default_rng(5)
    centre, r = (0.40, 0.02), 0.0035  # a thin cane: 2 px of boundary error is 20 % of its width
    cams = [look_at([0.10, 0.02 + 0.03 * np.sin(k), 0.52], [0.40, 0.02, 0.50], 4.0 * k - 16.0) for k in range(9)]
    errors = [-2, -1, 0, 1, 2, 1, -1, 0, 2]
    frames, plain, instances = [], [], []
    for k, T in enumerate(cams):
        pts, mask = ray_cast_cylinder(T, centre, r, (0.44, 0.56), depth_sigma=sigma, erode_px=0, rng=rng)
        depth = np.zeros(mask.shape)
        depth[mask] = ((pts - T[:3, 3]) @ T[:3, :3])[:, 2]  # the D405's depth: the cane, nothing behind it in range
        noisy = grow(mask, errors[k])
        frames.append(frame_with(noisy, T, depth))
        plain.append(frame_with(noisy, T))
        instances.append([Instance("cane", noisy, 0.9, 1)])
    cane = cane_organ(np.zeros((0, 3)), centre, 0.45, 0.55, np.zeros(0, int))
    cane.diameters = np.full(len(cane.axis), 2 * r)
    views = MaskViews.of_scan(frames, instances)
    on_mask = mask_widths(cane, MaskViews.of_scan(plain, instances), 0.01, 0.08, depth_edge_px=2.0)
    on_depth = mask_widths(cane, views, 0.01, 0.08, depth_edge_m=0.015, depth_edge_px=2.0)
    assert np.ptp(on_mask) > 2.0e-3  # no depth: the mask's edges, 4 px apart from view to view
    assert np.ptp(on_depth) < 0.8e-3 and np.median(on_depth) == pytest.approx(2 * r, abs=0.35e-3)
    assert mask_widths(cane, views, 0.01, 0.08) == pytest.approx(on_mask)  # depth_edge_px 0: the mask's edges
    assert vigour_mask_width(cane, views, VigourConfig(), 0.01, 0.08) == pytest.approx(2 * r, abs=0.25e-3)


def ray_cast_cone(T: np.ndarray, centre_xy, r0: float, taper: float, z0: float, z_range) -> np.ndarray:
    """The hit mask of a vertical cone of radius ``r0 + taper * (z - z0)`` seen by the camera T (pixel-exact)."""
    v, u = np.mgrid[0:K.height, 0:K.width]
    d = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], axis=-1) @ T[:3, :3].T
    o = T[:3, 3]
    x0, y0, R0 = o[0] - centre_xy[0], o[1] - centre_xy[1], r0 + taper * (o[2] - z0)
    a = d[..., 0] ** 2 + d[..., 1] ** 2 - (taper * d[..., 2]) ** 2
    b = 2.0 * (x0 * d[..., 0] + y0 * d[..., 1] - R0 * taper * d[..., 2])
    disc = b * b - 4.0 * a * (x0**2 + y0**2 - R0**2)
    t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a), np.nan)
    z = o[2] + t * d[..., 2]
    return (disc >= 0) & (z >= z_range[0]) & (z <= z_range[1])


def test_mask_width_carries_a_part_of_the_window_to_its_middle_along_the_canes_taper():
    """A tapering cane (0.2 mm of diameter per cm, as near a cane's base) whose vigour window's upper 2 cm are
    hidden in every view by a cane 2 cm in front: the views see the window's thicker bottom and the thinner
    stretch above it. Their widths, brought to the window's middle along the taper fitted on them, give the
    window's mean; read as they are, the stretch above outnumbers the bottom and the cane reads thin."""
    centre, r_mid, taper, z_mid = (0.40, 0.02), 0.0040, -0.01, 0.485  # window 0.46 .. 0.51 (base at 0.45)
    cams = [look_at([0.20, 0.02 + 0.03 * np.sin(k), 0.50], [0.40, 0.02, 0.50], 5.0 * k - 15.0) for k in range(7)]
    frames, instances = [], []
    for T in cams:
        mask = ray_cast_cone(T, centre, r_mid, taper, z_mid, (0.44, 0.62))
        front = ray_cast_cone(T, (0.38, 0.02), 0.009, 0.0, z_mid, (0.49, 0.51))  # hides 0.489 .. 0.511 of the cane
        frames.append(frame_with(mask & ~front, T))
        instances.append([Instance("cane", mask & ~front, 0.9, 1), Instance("cane", front, 0.9, 2)])
    cane = cane_organ(np.zeros((0, 3)), centre, 0.45, 0.62, np.zeros(0, int))
    views = MaskViews.of_scan(frames, instances)
    cfg = VigourConfig(occluder_px=0.0)
    d = vigour_mask_width(cane, views, cfg)
    assert d == pytest.approx(2 * r_mid, abs=0.1e-3)  # a pixel is 0.45 mm there
    flat = vigour_mask_width(cane, views, cfg.model_copy(update={"taper_min_span_m": 0.2}))  # no taper fitted
    assert 2 * r_mid - flat > 0.12e-3 and 2 * r_mid - flat > abs(d - 2 * r_mid) + 0.08e-3
    # A taper steeper than taper_max_per_m (here 1 % of the width per metre) is not believed: none is used.
    assert vigour_mask_width(cane, views, cfg.model_copy(update={"taper_max_per_m": 1.0})) == pytest.approx(flat)


def test_taper_slope_fits_the_views_together_and_rejects_what_cannot_be_a_taper():
    s = np.arange(0.0, 0.1, 0.002)
    views = [(s, 0.008 - 0.02 * s + off) for off in (-0.0006, 0.0, 0.0009)]  # each view's boundary error apart
    assert taper_slope(views, 0.02) == pytest.approx(-0.02, abs=1e-6)
    assert taper_slope([(v[0][:8], v[1][:8]) for v in views], 0.02) == 0.0  # 1.4 cm of samples: too short
    assert taper_slope(views, 0.02, max_per_m=2.0) == 0.0  # 0.02 / 0.0072 m = 2.8 per metre: steeper than 2
    hidden = [(s[:20], 0.008 - 0.12 * s[:20])]  # 57 % of the width lost over 3.8 cm: a neighbour hiding more of it
    assert taper_slope(hidden, 0.02, max_per_m=4.0) == 0.0


# ---------------------------------------------------------------------------------------------- eqs 4.1 / 4.2 / 4.4
def test_verticality_eq_4_2():
    up, row = np.array([0, 0, 1.0]), np.array([0, 1.0, 0])
    v, (lat, cross) = verticality([0, 0, 0], [0.01, 0.05, 0.10], up, row, 30.0, 30.0)
    assert (lat, cross) == pytest.approx((0.5, 0.1)) and v
    assert not verticality([0, 0, 0], [0.0, 0.06, 0.10], up, row, 30.0, 30.0)[0]  # 31 deg along the row
    assert not verticality([0, 0, 0], [0.06, 0.0, 0.10], up, row, 30.0, 30.0)[0]  # 31 deg across it
    assert verticality([0, 0, 0], [0.0, 0.01, -0.10], up, row, 30.0, 30.0)[0]  # |dz|: straight down counts too


def test_verticality_chord_carries_its_start_down_from_above_a_hooked_base():
    # A cane leaning 31 deg along the row (ratio 0.60, not vertical at 30 deg) whose fitted axis hooks 3 mm sideways
    # over its first centimetre above where it emerges (its underside merged into the spur): the axis point there
    # makes it read 0.58, vertical (seed 1's 5:5); the start carried down from 1 cm up reads it right.
    up, row = np.array([0, 0, 1.0]), np.array([0, 1.0, 0])
    direction = np.array([0.0, 0.6, 1.0]) / np.linalg.norm([0.0, 0.6, 1.0])
    s = np.linspace(0.0, 0.25, 126)
    axis = s[:, None] * direction[None, :]
    axis[:, 1] += 0.003 * np.clip(1.0 - (s - 0.02) / 0.01, 0.0, 1.0)  # the hook: 3 mm at s <= 2 cm, none from 3 cm
    cane = Organ(3, "cane", axis, np.full(len(s), 0.012), base_s=0.02)
    truth = verticality(cane.point_at(0.02) - [0.0, 0.003, 0.0], cane.point_at(0.17), up, row, 30.0, 30.0)
    assert truth[1][0] == pytest.approx(0.6, abs=1e-3) and not truth[0]
    hooked = verticality(*verticality_chord(cane, 0.15), up, row, 30.0, 30.0)
    assert hooked[0] and hooked[1][0] < 0.58  # the axis point itself: the hook
    start, end = verticality_chord(cane, 0.15, base_skip_m=0.01)
    assert np.linalg.norm(start - (0.02 * direction)) < 0.002 and np.allclose(end, cane.point_at(0.17))  # on the line
    carried = verticality(start, end, up, row, 30.0, 30.0)
    assert not carried[0] and carried[1][0] == pytest.approx(0.6, abs=0.005)
    short = Organ(4, "cane", axis[:9], np.full(9, 0.012), base_s=0.0)  # 1.6 cm: too short to carry it: the axis point
    assert np.allclose(verticality_chord(short, 0.15, base_skip_m=0.01)[0], short.point_at(0.0))
    cane.base_point = 0.02 * direction  # where the junction model's cylinder axis leaves the parent: taken first
    assert np.allclose(verticality_chord(cane, 0.15, 0.01, junction=True)[0], cane.base_point)
    assert np.allclose(verticality_chord(cane, 0.15, 0.01)[0], start)  # not asked for: carried down as before


@pytest.mark.parametrize(("deg", "expected"), [(0, "dorsal"), (55, "dorsal"), (65, "intermediate"), (90, "intermediate"),
                                               (-115, "intermediate"), (125, "ventral"), (180, "ventral")])
def test_location_eq_4_1_in_3d(deg, expected):
    cordon = Organ(1, "cordon", np.array([[0.4, -0.3, 0.45], [0.4, 0.3, 0.45]]), np.full(2, 0.05))
    a = np.radians(deg)
    d = np.array([-np.sin(a), 0.0, np.cos(a)])  # around the cordon axis (y), 0 = up
    root = Organ(2, "spur", np.array([[0.4, 0.0, 0.45]]) + np.linspace(0, 0.06, 13)[:, None] * d, np.full(13, 0.012),
                 parent=1, parent_s=0.3)
    root.base_s = leave_s(root.axis, cordon.axis, 0.025)
    assert location(root, cordon, np.array([0, 0, 1.0]), AssessmentConfig()) == expected


def test_spacing_eq_4_4_min_and_max():
    assert spacing([0, 0, 0], [[0.05, 0, 0], [-0.12, 0, 0]], "min") == pytest.approx(0.05)
    assert spacing([0, 0, 0], [[0.05, 0, 0], [-0.12, 0, 0]], "max") == pytest.approx(0.12)
    assert spacing([0, 0, 0], []) is None


# ---------------------------------------------------------------------------------------------- axis and graph
def front(rng, a, b, r: float, n: int, view=(1.0, 0.0, 0.0)) -> np.ndarray:
    """Points on the camera-facing half of a cylinder from a to b, uniform across its silhouette."""
    a, b, view = np.asarray(a, float), np.asarray(b, float), np.asarray(view, float)
    t = (b - a) / np.linalg.norm(b - a)
    vp = view - t * (view @ t)
    vp /= np.linalg.norm(vp)
    lat = np.cross(t, vp)
    s = rng.uniform(0, 1, n)[:, None]
    lo = rng.uniform(-r, r, n)[:, None]
    return a + s * (b - a) + lo * lat - np.sqrt(r * r - lo * lo) * vp


def test_fit_axis_follows_a_bend_and_an_elbow():
    rng = np.random.default_rng(0)
    ang = np.linspace(0, np.pi / 2, 40)
    centre = np.column_stack([np.zeros(40), 0.3 * np.sin(ang) - 0.15, 0.3 - 0.3 * np.cos(ang)])  # quarter circle
    pts = np.vstack([front(rng, centre[i], centre[i + 1], 0.005, 80) for i in range(39)])
    axis = fit_axis(pts, 0.006, 0.008, 0.015)
    s, d, _ = closest(centre, axis)
    assert np.max(d) < 0.006 and length(axis) == pytest.approx(length(centre), rel=0.05)
    trunk = front(rng, [0, -0.2, 0.0], [0, -0.2, 0.4], 0.02, 3000)
    arm = front(rng, [0, -0.2, 0.4], [0, 0.3, 0.4], 0.02, 4000)
    axis = fit_axis(np.vstack([trunk, arm]), 0.016, 0.02, 0.06)
    assert length(axis) == pytest.approx(0.9, rel=0.06)
    assert abs(axis[0][2] - axis[-1][2]) > 0.3  # one end on the trunk, the other on the arm


def cane_hidden_over(seed: int, b, hidden: tuple[float, float], n: int = 1500):
    """(rng, a, b, unit direction, radius, points): the front of a 6 mm cane from the origin to ``b`` (the cameras
    look along +x) with the stretch ``hidden`` (arc lengths, m) seen in no view."""
    rng = np.random.default_rng(seed)
    a, b, r = np.zeros(3), np.asarray(b, float), 0.003
    t = (b - a) / np.linalg.norm(b - a)
    pts = front(rng, a, b, r, n)
    s = (pts - a) @ t
    return rng, a, b, t, r, pts[(s < hidden[0]) | (s > hidden[1])]


@pytest.mark.parametrize("tolerance", [0.0, 0.5])
@pytest.mark.parametrize("seed", range(6))
def test_fit_axis_with_one_sided_fits_interpolated_runs_straight_across_a_stretch_hidden_in_every_view(
        seed: int, tolerance: float):
    # A 6 mm cane hidden in every view over 2.7 cm (more than the bandwidth, less than twice it), a sliver of its
    # side seen just above the gap: a local line through the few points beside the gap had an ill-defined slope,
    # its extrapolation ran 2-6 cm off, and the axis' next pass folded back on itself (seed 0's 34:2 at perfect:
    # the perceived cane 4 cm longer between its nodes 2 and 3, the cut 23 mm off).
    rng, a, b, t, r, pts = cane_hidden_over(seed, [0.03, 0.09, 0.28], (0.12, 0.147))
    side = np.cross(t, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    sliver = a + rng.uniform(0.147, 0.151, 12)[:, None] * t + r * side + rng.normal(0.0, 0.0005, (12, 3))
    axis = fit_axis(np.vstack([pts, sliver]), 0.006, 0.008, 0.016, one_sided=True, one_sided_tolerance=tolerance)
    _, d, _ = closest(np.array([a, b]), axis)
    assert np.max(d) < 0.006 + tolerance * 0.016  # a one-sided fit within the tolerance of the straight course is kept
    assert length(axis) == pytest.approx(np.linalg.norm(b - a), rel=0.03)
    _, d, _ = closest(np.array([a, b]), fit_axis(np.vstack([pts, sliver]), 0.006, 0.008, 0.016))
    assert np.max(d) > 0.006  # without the option the one-sided fit is extrapolated: its fold


@pytest.mark.parametrize("tolerance", [0.0, 0.5])
@pytest.mark.parametrize("seed", range(4))
def test_fit_axis_with_one_sided_fits_interpolated_keeps_a_small_group_seen_alone_below_a_hidden_stretch(
        seed: int, tolerance: float):
    # A 6 mm cane whose base shows over 6 mm, then hidden over 5 cm by a neighbour in front (seed 0's 13:6): the
    # axis runs straight from that group to the rest, neither zigzagging across the gap (15 mm off before) nor
    # dropping the group (the cane then lost its base, 2.8 cm from every parent).
    _, a, b, _, _, pts = cane_hidden_over(seed, [-0.02, 0.06, 0.24], (0.006, 0.056), 1400)
    axis = fit_axis(pts, 0.006, 0.008, 0.016, one_sided=True, one_sided_tolerance=tolerance)
    _, d, _ = closest(np.array([a, b]), axis)
    assert np.max(d) < 0.006 + tolerance * 0.016
    assert min(np.linalg.norm(axis[0] - a), np.linalg.norm(axis[-1] - a)) < 0.006
    assert length(axis) == pytest.approx(np.linalg.norm(b - a), rel=0.04)


@pytest.mark.parametrize("seed", range(4))
def test_fit_axis_keeps_one_sided_fits_that_run_within_the_tolerance_of_the_interpolated_course(seed: int):
    # A 6 mm cane hidden over 2 cm (more than the bandwidth): the one-sided fits beside the gap extrapolate along
    # the cane within half a bandwidth of the interpolated course and are kept as they are (replacing such fits
    # moved a clean cut by a fraction of a millimetre, across the scoring's bound: seed 1's 15:0 at perfect).
    _, a, b, _, _, pts = cane_hidden_over(seed, [0.02, 0.05, 0.30], (0.12, 0.14))
    plain = fit_axis(pts, 0.006, 0.008, 0.016)
    kept = fit_axis(pts, 0.006, 0.008, 0.016, one_sided=True, one_sided_tolerance=0.5)
    every = fit_axis(pts, 0.006, 0.008, 0.016, one_sided=True, one_sided_tolerance=0.0)
    assert np.array_equal(kept, plain)
    assert not np.array_equal(every, plain)  # the gap's fits are one-sided: tolerance 0 replaces them
    _, d, _ = closest(np.array([a, b]), kept)
    assert np.max(d) < 0.006


def fusion_of(parts: list[tuple[str, np.ndarray, tuple[int, ...]]], cams: dict[int, np.ndarray]) -> FusionResult:
    pts, cls, inst, view, instances = [], [], [], [], []
    rng = np.random.default_rng(5)
    for k, (name, p, views) in enumerate(parts):
        pts.append(p)
        cls.append(np.full(len(p), CLASS_IDS[name], np.uint8))
        inst.append(np.full(len(p), k, np.int32))
        view.append(rng.choice(np.array(views), len(p)).astype(np.int32))
        instances.append(FusedInstance(k, name, len(p), p.mean(0), p.min(0), p.max(0), 0.9, views))
    cloud = VineCloud(np.vstack(pts), np.concatenate(cls), np.full(sum(map(len, pts)), 0.9, np.float32),
                      np.concatenate(inst), np.concatenate(view), np.zeros(sum(map(len, pts)), np.int32))
    report = RegistrationReport("chain_loop", [ViewRegistration(v, True, "registered", T_base_camera=T)
                                               for v, T in cams.items()])
    return FusionResult(cloud, instances, report, [])


def test_build_plant_graph_parentage_nodes_and_false_positives():
    rng = np.random.default_rng(2)
    cams = {k: look_at([0.10, 0.02 * k - 0.1, 0.55], [0.40, 0.0, 0.50]) for k in range(12)}
    every = tuple(range(12))
    spur_top = np.array([0.40, 0.0, 0.50])
    d = np.array([0.0, 0.6, 1.0]) / np.linalg.norm([0.0, 0.6, 1.0])  # 31 deg off the spur: its base line meets the spur
    cane_a, cane_b = spur_top - 0.01 * np.array([0, 0, 1.0]), spur_top - 0.01 * np.array([0, 0, 1.0]) + 0.2 * d
    node_s = [0.04, 0.10, 0.16]
    parts = [
        ("cordon", front(rng, [0.4, -0.3, 0.45], [0.4, 0.3, 0.45], 0.025, 20000), every),
        ("spur", front(rng, [0.4, 0.0, 0.475], spur_top, 0.006, 600), every),
        ("cane", front(rng, cane_a + 0.012 * d, cane_b, 0.005, 2500), every),  # seen from where it leaves the spur
        *[("node", front(rng, cane_a + (s - 0.004) * d, cane_a + (s + 0.004) * d, 0.007, 80), every) for s in node_s],
        ("cane", front(rng, [0.4, 0.2, 0.62], [0.4, 0.25, 0.8], 0.005, 800), every),  # 15 cm above the cordon
        ("node", front(rng, [0.4, -0.2, 0.7], [0.4, -0.2, 0.705], 0.005, 40), (3,)),  # seen in one view only
    ]
    g = build_plant_graph(fusion_of(parts, cams))  # exact surface points: no pixel edge to put back
    spur, cane = g.organs[1], g.organs[2]
    assert spur.parent == 0 and cane.parent == 1 and g.organs[0].class_name == "cordon"
    assert np.linalg.norm(spur.origin - [0.4, 0.0, 0.45]) < 0.006  # on the cordon's axis
    assert np.linalg.norm(cane.origin - cane_a) < 0.008  # where it grows from, inside the spur
    assert [n.id for n in g.nodes_of(2)] == [3, 4, 5]
    s_nodes = [n.parent_s for n in g.nodes_of(2)]
    assert np.diff(s_nodes) == pytest.approx(np.diff(node_s), abs=0.004)
    reasons = {u["instance"]: u["reason"] for u in g.unattached}
    assert "from the surface of the nearest allowed parent" in reasons[6] and "1 view" in reasons[7]
    assert cane.radius * 2 == pytest.approx(0.010, abs=1.5e-3)
    assert g.row @ [0, 1.0, 0] == pytest.approx(1.0, abs=1e-3)
    assert arc_lengths(cane.axis)[-1] == pytest.approx(0.2, abs=0.02)


def test_parents_about_as_close_to_an_axis_end_are_told_apart_by_the_organs_points_there():
    # A spur (6 mm radius) and an arm (9 mm) 35 mm apart; the cane grows from the spur, but its fitted axis hooks
    # sideways at its base: its first vertex lies 1 mm closer to the arm's surface than to the spur's.
    def organ(oid, name, a, b, d, pts=None):
        axis = np.linspace(a, b, 11)
        return Organ(oid, name, axis, np.full(11, d), points=np.zeros((0, 3)) if pts is None else pts)
    spur = organ(1, "spur", [0.4, 0.0, 0.45], [0.4, 0.0, 0.50], 0.012)
    arm = organ(2, "arm", [0.4, 0.035, 0.45], [0.4, 0.035, 0.56], 0.018)
    seen = np.linspace([0.4, 0.0075, 0.492], [0.4, 0.02, 0.6], 200)  # the cane's points, from the spur's surface up
    axis = np.vstack([[0.4, 0.0165, 0.49], seen[10::20]])
    cane = Organ(3, "cane", axis, np.full(len(axis), 0.01), points=seen)
    cfg = PlantGraphConfig(tip_extension_m=0.0)
    assert points_gap(cane, 0, spur, 0.02) == pytest.approx(0.0015, abs=5e-4)
    assert points_gap(cane, 0, arm, 0.02) > 0.012
    gap, end, parent = choose_parent(cane, [spur, arm], cfg)
    assert (end, parent.id) == (0, 1) and gap == pytest.approx(0.0105, abs=1e-4)  # the axis end's gap to the spur
    assert choose_parent(cane, [spur, arm], cfg.model_copy(update={"attach_tie_m": 0.0}))[2].id == 2  # the axis alone
    far = cfg.model_copy(update={"attach_tie_m": 0.0005})  # the arm is 1 mm closer: no tie within 0.5 mm
    assert choose_parent(cane, [spur, arm], far)[2].id == 2
    assert points_gap(Organ(4, "cane", axis, np.full(len(axis), 0.01)), 0, spur, 0.02) == np.inf  # no points


def test_build_plant_graph_without_cordon_is_a_clear_error():
    rng = np.random.default_rng(0)
    cams = {0: look_at([0.1, 0.0, 0.5], [0.4, 0.0, 0.5])}
    fusion = fusion_of([("cane", front(rng, [0.4, 0, 0.45], [0.4, 0, 0.7], 0.005, 500), (0, 1, 2))], cams)
    with pytest.raises(PlantGraphError, match="no cordon instance"):
        build_plant_graph(fusion)
    assert UNASSIGNED == -1


def test_organ_surface_points_go_all_round_the_wood_from_where_it_emerges():
    axis = np.c_[np.zeros(21), np.zeros(21), np.linspace(0.0, 0.2, 21)]
    cane = Organ(3, "cane", axis, np.full(21, 0.010), base_s=0.05)
    cordon = Organ(1, "cordon", np.c_[np.linspace(-0.3, 0.3, 21), np.zeros(21), np.zeros(21)], np.full(21, 0.05))
    pts = organ_surface_points(PlantGraph({1: cordon, 3: cane}), step_m=0.002)
    assert len(pts) > 0
    r = np.linalg.norm(pts[:, :2], axis=1)
    assert np.allclose(r, 0.005, atol=1e-6)  # on the surface, 5 mm from the axis
    assert pts[:, 2].min() >= 0.05 - 1e-9 and pts[:, 2].max() == pytest.approx(0.2, abs=0.002)  # from base_s on
    ang = np.arctan2(pts[:, 1], pts[:, 0])
    assert np.histogram(ang, bins=8, range=(-np.pi, np.pi))[0].min() > 0  # every side, the back included


def test_removed_surface_points_are_what_a_cut_takes_off_and_nothing_below_it():
    """A spur (vertical, 12 cm) with a cane at 3 cm (kept) and one at 8 cm, and a node on the upper cane: a cut on
    the spur at 6 cm removes the spur above it and the upper cane, not the spur below nor the lower cane."""
    n = 25
    spur = Organ(2, "spur", np.c_[np.zeros(n), np.zeros(n), np.linspace(0.0, 0.12, n)], np.full(n, 0.014), parent=1)
    low = Organ(3, "cane", np.c_[np.linspace(0.0, 0.15, n), np.zeros(n), np.full(n, 0.03)], np.full(n, 0.008),
                parent=2, parent_s=0.03)
    high = Organ(4, "cane", np.c_[np.zeros(n), np.linspace(0.0, 0.15, n), np.full(n, 0.08)], np.full(n, 0.008),
                 parent=2, parent_s=0.08)
    node = Organ(5, "node", np.array([[0.0, 0.05, 0.08], [0.0, 0.051, 0.08]]), parent=4, parent_s=0.05)
    cordon = Organ(1, "cordon", np.c_[np.linspace(-0.3, 0.3, n), np.zeros(n), np.full(n, -0.02)], np.full(n, 0.05))
    graph = PlantGraph({1: cordon, 2: spur, 3: low, 4: high, 5: node})
    pts = removed_surface_points(graph, 2, np.array([0.0, 0.0, 0.06]), step_m=0.002, gap_m=0.006, attach_margin_m=0.01)
    on_spur = np.linalg.norm(pts[:, :2], axis=1) <= 0.0071
    assert pts[on_spur, 2].min() >= 0.066 - 1e-9 and pts[on_spur, 2].max() == pytest.approx(0.12, abs=0.002)
    assert np.any(pts[:, 1] > 0.1)  # the upper cane, to its end
    assert not np.any(pts[:, 0] > 0.02)  # nothing of the lower cane
    assert len(removed_surface_points(graph, 2, np.array([0.0, 0.0, 0.125]))) == 0  # above the end: nothing
    with pytest.raises(ValueError, match="organ_id"):
        removed_surface_points(graph, 9, np.zeros(3))
    # what it leaves standing within 10 cm: the spur below the cut, the lower cane, the cordon; not the upper cane
    kept = kept_surface_points(graph, 2, np.array([0.0, 0.0, 0.06]), radius_m=0.10, step_m=0.002, gap_m=0.006,
                               attach_margin_m=0.01)
    on_spur = np.linalg.norm(kept[:, :2], axis=1) <= 0.0071
    assert kept[on_spur, 2].max() <= 0.066 + 1e-9 and kept[on_spur, 2].min() < 0.01
    assert np.any(kept[:, 0] > 0.05)  # the lower cane
    assert np.any(kept[:, 2] < -0.02)  # the cordon under the spur
    assert not np.any((kept[:, 1] > 0.02) & (kept[:, 2] > 0.01))  # nothing of the upper cane
    assert np.all(np.linalg.norm(kept - [0.0, 0.0, 0.06], axis=1) <= 0.10 + 1e-9)
    with pytest.raises(ValueError, match="organ_id"):
        kept_surface_points(graph, 9, np.zeros(3), radius_m=0.1)
    # a child the model attaches within attach_margin_m (default 2 cm) above the cut may grow from below it: it stays
    near = np.array([0.0, 0.0, 0.065])
    assert not np.any(removed_surface_points(graph, 2, near, step_m=0.002)[:, 1] > 0.1)
    assert np.any(kept_surface_points(graph, 2, near, radius_m=0.10, step_m=0.002)[:, 1] > 0.05)
