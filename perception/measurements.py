"""Measurements on the plant graph (thesis 4.2.2 and 5.1.6), pure functions.

- **Vigour**: the diameter of the basal cane, mean over a window from where it emerges from its parent
  (``VigourConfig.from_m`` .. ``to_m`` above its base). Three estimators:

  * ``vigour_baseline``: the thesis' (5.1.6): the cane's points are cut into 20 vertical segments, each segment's
    thickness is the distance between ``(mean_x, min_y, mean_z)`` and ``(mean_x, max_y, mean_z)`` (y: the
    horizontal direction along the row), outliers are removed (Tukey's fences) and the rest averaged. The fused
    cloud keeps one point per voxel, so a 2.5 mm segment holds few points and their spread falls short of the
    cane's width; depth noise moves points along the camera's rays and adds to it.
  * ``vigour_mask_width`` (the default when the segmented views are at hand): in each view the cane's mask is
    measured across its projected axis and the width in pixels is scaled by the depth of the fitted axis over
    the focal length, at samples every 2 mm over the window and the stretch above it; each sample is carried to
    the window's middle along the cane's taper (fitted on all of them), each view's widths give their 65th
    percentile, and the mean over the views (10 % trimmed) is the vigour. The scale is the fitted axis' depth,
    not the noisy pixels', and a segmenter's boundary error, which differs from view to view, averages out;
    each end of a run across the cane moves (by ``depth_edge_px`` at most) onto the depth image's edge of the
    cane, which a segmenter's boundary error does not move.
  * ``vigour_silhouette`` (the same idea on the fused cloud alone): every point is moved along the ray it was
    measured on (its view's registered camera -> the point) onto the plane through the cane's axis facing that
    camera, where its offset across the axis depends on its pixel only; per 10 mm slice the spread of the
    offsets (less the most extreme point on each side), the 75th percentile over the slices, plus the pixels
    fusion peeled off each mask edge (``edge_loss_px``).

- **Verticality** (eq. 4.2) on the chord d from where the cane emerges to ``verticality_length_m`` along it
  (``verticality_chord``; the whole cane with 0): lateral ratio ``|d . row| / |d . up|`` and cross ratio
  ``|d . (up x row)| / |d . up|``, vertical when both are at most ``tan(alpha_L)``, ``tan(alpha_C)``. The fitted
  axis' first centimetres, where the cane's underside merges into its parent, are pulled sideways by millimetres,
  and a 3 mm sideways error moves the ratio of a 15 cm chord by 0.02, enough to cross the threshold (tan 30 deg =
  0.577) for a cane within that of it. So, perceived, the chord starts where the junction model's cylinder axis of the cane
  leaves its parent's wood (``Organ.base_point``, ``verticality_start: junction``) and, where the model did not fit
  (a cane on the cordon, too few points), at the axis' chord from ``verticality_base_skip_m`` above where the cane
  emerges over the next ``VERTICALITY_BASE_FIT_M``, carried straight back down.
- **Location** (eq. 4.1 in 3D): the angle between the vertical and the root's direction, read just outside the
  cordon's surface and projected across the cordon axis: dorsal within ``alpha_D / 2`` of the top, ventral within
  ``alpha_V / 2`` of the bottom, intermediate otherwise.
- **Spacing** (eq. 4.4): the distance from a region's origin to the origins of the previous and next regions along
  the cordon, aggregated by ``min`` or ``max``.
- **Distance to the cordon** along the plant: ``PlantGraph.plant_distance``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from scipy.stats import theilslopes, trim_mean

from perception import polyline as pl
from perception.plant_types import Organ, PlantGraph
from perception.rules_config import AssessmentConfig, VigourConfig
from perception.types import CameraIntrinsics, Instance, RGBDFrame

PROFILE_POINTS = 6000

# ---------------------------------------------------------------------------------------------- points of a window
def _radius_along(organ: Organ, s: np.ndarray) -> np.ndarray:
    d = organ.diameters
    ok = np.isfinite(d)
    if not ok.any():
        return np.full(len(s), np.nan)
    return np.interp(s, pl.arc_lengths(organ.axis)[ok], d[ok]) / 2.0


def window(organ: Organ, s0: float, s1: float, tolerance: float) -> np.ndarray:
    """Indices of the organ's points whose projection on its axis falls in ``[s0, s1]`` and that lie within
    ``tolerance`` of its surface (the distance to the axis minus the organ's radius there, or twice the median
    distance when the radius is unknown)."""
    if len(organ.points) == 0 or len(organ.axis) < 2:
        return np.zeros(0, np.int64)
    s, d, _ = pl.closest(organ.axis, organ.points)
    inside = (s >= s0) & (s <= s1)
    if not inside.any():
        return np.zeros(0, np.int64)
    radius = _radius_along(organ, s[inside])
    fallback = 2.0 * float(np.median(d[inside]))
    limit = np.where(np.isfinite(radius), radius, fallback) + tolerance
    idx = np.flatnonzero(inside)
    return idx[d[inside] <= limit]


# ---------------------------------------------------------------------------------------------- vigour
def silhouette_offsets(organ: Organ, graph: PlantGraph, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the organ's points ``idx``: (arc length, offset across the axis on the plane facing the point's camera,
    distance from that camera to the axis), all in m. Points of views without a known camera use the graph's mean
    line of sight and their own position (no ray correction)."""
    p = organ.points[idx]
    s, _, _ = pl.closest(organ.axis, p)
    a = pl.points_at(organ.axis, s)
    t = pl.tangents_at(organ.axis, s, 0.005)
    views = organ.point_views[idx] if len(organ.point_views) == len(organ.points) else np.full(len(idx), -1)
    cams = np.full((len(idx), 3), np.nan)
    for v in np.unique(views):
        if int(v) in graph.cameras:
            cams[views == v] = graph.cameras[int(v)][:3, 3]
    known = np.all(np.isfinite(cams), axis=1)
    c0 = np.where(known[:, None], cams, 0.0)
    los = np.where(known[:, None], a - c0, graph.view[None, :])
    los /= np.maximum(np.linalg.norm(los, axis=1, keepdims=True), 1e-12)
    n = los - np.einsum("ij,ij->i", los, t)[:, None] * t  # the plane's normal: line of sight across the axis
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    ray = p - c0
    denom = np.einsum("ij,ij->i", ray, n)
    ok = known & (np.abs(denom) > 1e-9)
    lam = np.where(ok, np.einsum("ij,ij->i", a - c0, n) / np.where(ok, denom, 1.0), 1.0)
    x = np.where(ok[:, None], c0 + lam[:, None] * ray, p)
    offset = np.einsum("ij,ij->i", x - a, np.cross(t, n))
    dist = np.where(known, np.linalg.norm(a - c0, axis=1), np.nan)
    return s, offset, dist


def _silhouette_width(s: np.ndarray, off: np.ndarray, dist: np.ndarray, graph: PlantGraph, cfg: VigourConfig,
                      s0: float, s1: float) -> float | None:
    """Slice the offsets along the axis; a slice's width is the spread of its offsets without the most extreme
    point on each side; the organ's is the 75th percentile over the slices (occluders narrow some slices)."""
    sel = (s >= s0) & (s <= s1)
    if sel.sum() < 8:
        return None
    s, off, dist = s[sel], off[sel], dist[sel]
    edges = np.arange(s0, max(s1, s0 + cfg.slice_m) + 1e-9, cfg.slice_m)
    which = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, max(len(edges) - 2, 0))
    widths = []
    for k in np.unique(which):
        v = np.sort(off[which == k])
        if len(v) >= 6:
            widths.append(float(v[-2] - v[1]))
    if not widths:
        v = np.sort(off)
        widths = [float(v[-2] - v[1])]
    width = float(np.percentile(widths, 75))
    if graph.focal_px and np.isfinite(dist).any():
        # Put back the pixels fusion peeled off each edge. (Within one view the outermost pixel centres also lie half
        # a pixel inside the silhouette, but the views' pixel grids fall differently on the cane: their union
        # reaches the silhouette.)
        width += 2.0 * cfg.edge_loss_px * float(np.nanmedian(dist)) / graph.focal_px
    return width


def vigour_silhouette(organ: Organ, graph: PlantGraph, cfg: VigourConfig | None = None,
                      s0: float | None = None, s1: float | None = None) -> float | None:
    """Mean diameter (m) over ``[s0, s1]`` (default: the vigour window) by the silhouette estimator (module
    docstring); None when fewer than 8 points fall in the window."""
    cfg = cfg or VigourConfig()
    if s0 is None or s1 is None:
        s0, s1 = vigour_window(organ, cfg)
    idx = window(organ, s0, min(s1, organ.length), cfg.surface_tolerance_m)
    if len(idx) < 8:
        return None
    s, off, dist = silhouette_offsets(organ, graph, idx)
    return _silhouette_width(s, off, dist, graph, cfg, s0, s1)


@dataclass
class MaskViews:
    """The segmented views of a scan, for the mask-width vigour: frames, each frame's instances, and the camera
    pose of each view in base_link (registered where fusion accepted the view, else the frame's own)."""

    frames: Sequence[RGBDFrame]
    instances: Sequence[Sequence[Instance]]
    poses: dict[int, np.ndarray]

    @classmethod
    def of_scan(cls, frames: Sequence[RGBDFrame], instances: Sequence[Sequence[Instance]],
                registered: dict[int, np.ndarray] | None = None) -> MaskViews:
        if len(frames) != len(instances):
            raise ValueError(f"mask views: {len(frames)} frames but {len(instances)} instance lists")
        poses = {k: np.asarray((registered or {}).get(k, f.T_base_camera), float) for k, f in enumerate(frames)}
        return cls(frames, instances, poses)


def _depth_edges(depth: np.ndarray, uu: np.ndarray, vv: np.ndarray, inside_img: np.ndarray, lo: int, hi: int,
                 axis_depth: float, tol_m: float, slack: int, blocker: np.ndarray | None) -> tuple[int, int]:
    """The ends (sample indices) of a mask run moved onto the depth silhouette: each end comes in past samples
    whose depth is not within ``tol_m`` of ``axis_depth`` (missing depth included: beyond a cane there is the far
    background or nothing in range) and goes out over samples whose depth is, by at most ``slack`` samples
    either way and never into another organ's mask (``blocker``). A line with no valid depth keeps the mask's
    ends (a frame without depth, a cane whose depth is all lost)."""
    d = np.zeros(len(uu))
    d[inside_img] = depth[vv[inside_img], uu[inside_img]]
    ok = np.isfinite(d) & (d > 0.0)
    if not ok[lo:hi + 1].any():
        return lo, hi
    on = ok & (np.abs(d - axis_depth) <= tol_m)
    free = inside_img.copy()
    if blocker is not None:
        free[inside_img] &= ~blocker[vv[inside_img], uu[inside_img]]
    a, b = lo, hi
    while a < b and a < lo + slack and not on[a]:
        a += 1
    while b > a and b > hi - slack and not on[b]:
        b -= 1
    if a == lo:
        while a > 0 and a > lo - slack and on[a - 1] and free[a - 1]:
            a -= 1
    if b == hi:
        while b < len(uu) - 1 and b < hi + slack and on[b + 1] and free[b + 1]:
            b += 1
    return a, b


def _run_length(mask: np.ndarray, u: float, v: float, du: float, dv: float, reach_px: float,
                step_px: float = 0.25, off_centre: float = 0.3, blocker: np.ndarray | None = None,
                depth: np.ndarray | None = None, axis_depth: float = 0.0, edge_px: float = 0.0,
                depth_tol_m: float = 0.0, edge_slack_px: float = 0.0) -> float | None:
    """Length (px) of the run of mask pixels crossed by the line through (u, v) along (du, dv) that contains
    (u, v) or starts within 3 px of it; None when the run reaches ``reach_px`` or the image border (unbounded),
    or when (u, v), the projected axis, lies off the run's middle by more than ``off_centre`` of its length
    (at least 2 px): the rest of the organ is hidden there, what shows is a sliver. With a ``blocker`` (the other
    organs' masks of the view), a run that ends within ``edge_px`` of a blocker pixel whose depth is nearer than
    ``axis_depth`` (or unknown) is None as well: that end is not the organ's silhouette but where an organ in
    front (a neighbour, the parent it grows out of) hides it. With ``depth_tol_m`` and ``edge_slack_px``, the
    run's ends are moved onto the depth image's silhouette of the organ (``_depth_edges``): a segmenter's mask
    edge is off by a pixel or two, and differently in every view; where the organ stands against the far
    background its depth edge is not."""
    h, w = mask.shape
    t = np.arange(-reach_px, reach_px + 1e-9, step_px)
    uu = np.rint(u + t * du).astype(int)
    vv = np.rint(v + t * dv).astype(int)
    inside_img = (uu >= 0) & (uu < w) & (vv >= 0) & (vv < h)
    inside = np.zeros(len(t), bool)
    inside[inside_img] = mask[vv[inside_img], uu[inside_img]]
    centre = len(t) // 2
    near = np.flatnonzero(inside & (np.abs(t) <= 3.0))
    if near.size == 0:
        return None
    k = int(near[np.argmin(np.abs(near - centre))])
    lo = hi = k
    while lo > 0 and inside[lo - 1]:
        lo -= 1
    while hi < len(t) - 1 and inside[hi + 1]:
        hi += 1
    if lo == 0 or hi == len(t) - 1 or not inside_img[lo - 1] or not inside_img[hi + 1]:
        return None
    if depth is not None and depth_tol_m > 0.0 and edge_slack_px > 0.0:
        lo, hi = _depth_edges(depth, uu, vv, inside_img, lo, hi, axis_depth, depth_tol_m,
                              int(round(edge_slack_px / step_px)), blocker)
    length = (hi - lo + 1) * step_px
    if abs(0.5 * (t[lo] + t[hi])) > max(2.0, off_centre * length):
        return None
    if blocker is not None and edge_px > 0.0:
        for end, step in ((hi, 1), (lo, -1)):
            for j in range(1, int(np.ceil(edge_px / step_px)) + 1):
                q = end + step * j
                if q < 0 or q >= len(t) or not inside_img[q]:
                    break
                if blocker[vv[q], uu[q]]:
                    d = float(depth[vv[q], uu[q]]) if depth is not None else np.nan
                    if not np.isfinite(d) or d <= 0.0 or d < axis_depth:
                        return None
    return length


def mask_width_samples(organ: Organ, views: MaskViews, s0: float, s1: float, sample_m: float = 0.002,
                       reach_m: float = 0.04, min_coverage: float = 0.5, occluder_px: float = 0.0,
                       depth_edge_m: float = 0.0, depth_edge_px: float = 0.0,
                       seen_gap_m: float = 0.0) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per view (its index) that measured at least two samples over ``[s0, s1]``: (their arc lengths along the
    organ's axis, the width (m) of the organ's mask across its projected axis there).

    In each view the mask of the organ's class covering most of the projected axis samples (at least
    ``min_coverage`` of them) is the organ's; at each sample the run of mask pixels across the projected axis is
    measured and scaled by the axis' depth in that camera over the focal length. Depth noise does not enter
    (the depth is the fitted axis'), and a segmenter's boundary error, which differs from view to view, is
    averaged out by the mean over the views (``vigour_mask_width``). With ``occluder_px`` > 0, samples whose
    run ends within that many pixels of another organ's mask in front are left out (``_run_length``): a cane
    growing out of its parent's wood, or behind a neighbour, shows only a sliver there; so are the samples whose
    projected axis lies behind another surface in that view (the depth there nearer than the organ's axis by more
    than its radius plus ``depth_edge_m``: the mask on the axis is what hides it). With ``depth_edge_px`` >
    0, each run's ends move by up to that many pixels onto where the depth image leaves the organ (depth within
    the organ's radius plus ``depth_edge_m`` of its axis' depth). With ``seen_gap_m`` > 0 (and the organ's cloud
    points known), only the samples within that arc length of one of its points are read: where none lies, the
    organ was hidden in every view (its axis bridges the gap) and the mask on its projected axis is whatever hid it."""
    ss = np.arange(s0, min(s1, organ.length) + 1e-9, sample_m)
    if seen_gap_m > 0.0 and len(ss) and len(organ.points):
        ss = ss[seen_samples(organ, ss, seen_gap_m)]
    if len(ss) < 2:
        return {}
    P = pl.points_at(organ.axis, ss)
    T = pl.tangents_at(organ.axis, ss, 0.005)
    r = organ.radius
    tol_m = depth_edge_m + (r if np.isfinite(r) else 0.0)
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for k, frame in enumerate(views.frames):
        K = frame.intrinsics
        pose = views.poses.get(k, frame.T_base_camera)
        projected = _project_samples(K, pose, P, T)
        if projected is None:
            continue
        pc, u, v, du, dv, n, ok = projected
        ui, vi = np.rint(u[ok]).astype(int), np.rint(v[ok]).astype(int)
        best = _organ_instance(views.instances[k], organ.class_name, vi, ui, min_coverage)
        if best is None:
            continue
        blocker = None
        if occluder_px > 0.0 or depth_edge_px > 0.0:
            blocker = _blocker_mask(views.instances[k], best)
        widths, at = _view_widths(frame, best, blocker, ss, pc, u, v, du, dv, n, ok, ui, vi, reach_m, occluder_px,
                                  depth_edge_px, tol_m)
        if len(widths) >= 2:
            out[k] = (np.asarray(at), np.asarray(widths))
    return out


def _project_samples(K: CameraIntrinsics, pose: np.ndarray, P: np.ndarray,
                     T: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """The axis samples in one camera (camera coords, pixels, image direction, usable ones): None with fewer than two usable."""
    R, t = pose[:3, :3], pose[:3, 3]
    pc = (P - t) @ R
    qc = (P + 0.002 * T - t) @ R
    ok = (pc[:, 2] > 0.05) & (qc[:, 2] > 0.05)
    if ok.sum() < 2:
        return None
    u = K.fx * pc[:, 0] / np.maximum(pc[:, 2], 1e-9) + K.cx
    v = K.fy * pc[:, 1] / np.maximum(pc[:, 2], 1e-9) + K.cy
    du = K.fx * qc[:, 0] / np.maximum(qc[:, 2], 1e-9) + K.cx - u
    dv = K.fy * qc[:, 1] / np.maximum(qc[:, 2], 1e-9) + K.cy - v
    n = np.hypot(du, dv)
    ok &= (n > 1e-6) & (u > -0.5) & (u < K.width - 0.5) & (v > -0.5) & (v < K.height - 0.5)
    if ok.sum() < 2:
        return None
    return pc, u, v, du, dv, n, ok


def _organ_instance(instances: Sequence[Instance], class_name: str, vi: np.ndarray, ui: np.ndarray,
                    min_coverage: float) -> Instance | None:
    """The view's mask of the organ's class covering most (at least min_coverage) of its projected axis: the organ's mask."""
    best, cover = None, 0.0
    for inst in instances:
        if inst.class_name != class_name:
            continue
        c = float(np.mean(inst.mask[vi, ui]))
        if c > cover:
            best, cover = inst, c
    if best is None or cover < min_coverage:
        return None
    return best


def _blocker_mask(instances: Sequence[Instance], best: Instance) -> np.ndarray:
    """The union of the view's other masks, where a run across the organ's mask stops (another organ in front)."""
    blocker = np.zeros(best.mask.shape, bool)
    for inst in instances:
        if inst is not best:
            blocker |= inst.mask
    return blocker


def _view_widths(frame: RGBDFrame, best: Instance, blocker: np.ndarray | None, ss: np.ndarray, pc: np.ndarray,
                 u: np.ndarray, v: np.ndarray, du: np.ndarray, dv: np.ndarray, n: np.ndarray, ok: np.ndarray,
                 ui: np.ndarray, vi: np.ndarray, reach_m: float, occluder_px: float, depth_edge_px: float,
                 tol_m: float) -> tuple[list, list]:
    """The mask widths (m) across the axis in one view and their arc lengths, samples hidden behind another surface left out."""
    K = frame.intrinsics
    widths, at = [], []
    idx = np.flatnonzero(ok)
    if occluder_px > 0.0 and frame.depth_m is not None:
        # The organ is behind another surface at its projected axis (the depth there is nearer than its front
        # by more than depth_edge_m): the mask covering the axis is whatever hides it, not the organ.
        dz = frame.depth_m[vi, ui].astype(float)
        idx = idx[~(np.isfinite(dz) & (dz > 0.0) & (dz < pc[idx, 2] - tol_m))]
    for i in idx:
        reach = reach_m * K.fx / pc[i, 2]
        run = _run_length(best.mask, u[i], v[i], -dv[i] / n[i], du[i] / n[i], reach, blocker=blocker,
                          depth=frame.depth_m, axis_depth=float(pc[i, 2]), edge_px=occluder_px,
                          depth_tol_m=tol_m, edge_slack_px=depth_edge_px)
        if run is not None:
            widths.append(run * pc[i, 2] / K.fx)
            at.append(ss[i])
    return widths, at


def mask_widths(organ: Organ, views: MaskViews, s0: float, s1: float, percentile: float = 65.0,
                **kwargs: float) -> list[float]:
    """Per view, the width (m) of the organ's mask across its projected axis over ``[s0, s1]``: the ``percentile``
    of its samples (``mask_width_samples``, whose keyword arguments it takes; another organ in front only ever
    narrows a sample)."""
    return [float(np.percentile(w, percentile)) for _, w in mask_width_samples(organ, views, s0, s1, **kwargs).values()]


def taper_slope(samples: Sequence[tuple[np.ndarray, np.ndarray]], min_span_m: float, max_per_m: float = np.inf,
                min_samples: int = 10) -> float:
    """The slope (m of width per m along the axis) of an organ's widths, Theil-Sen over every view's samples, each
    view's less its median (a view's scale and a segmenter's boundary error shift all of its widths alike); 0 when
    the samples span less than ``min_span_m`` of the axis or number fewer than ``min_samples``, and when the slope
    is steeper than ``max_per_m`` times their median width per metre: widths falling that fast along a cane are a
    neighbour hiding more of it further up, or an axis leaving it, not its taper (the simulated canes, which halve
    their diameter over 22-50 cm, taper by at most 3 per metre; real ones by less)."""
    if not samples:
        return 0.0
    s = np.concatenate([a for a, _ in samples])
    w = np.concatenate([b - np.median(b) for _, b in samples])
    if len(s) < min_samples or float(s.max() - s.min()) < max(min_span_m, 1e-9):
        return 0.0
    with np.errstate(invalid="ignore", divide="ignore"):  # its confidence interval, unused, of constant widths
        slope = float(theilslopes(w, s)[0])
    width = float(np.median(np.concatenate([b for _, b in samples])))
    return slope if abs(slope) <= max_per_m * width else 0.0


def seen_samples(organ: Organ, ss: np.ndarray, gap_m: float) -> np.ndarray:
    """Which arc lengths ``ss`` along the organ's axis lie within ``gap_m`` of the arc length of one of its cloud
    points (projected on the axis): the stretches of it some view saw (bool mask)."""
    s_pts = np.sort(pl.closest(organ.axis, organ.points)[0])
    k = np.clip(np.searchsorted(s_pts, ss), 1, len(s_pts) - 1) if len(s_pts) > 1 else np.zeros(len(ss), int)
    near = np.minimum(np.abs(s_pts[k] - ss), np.abs(s_pts[np.maximum(k - 1, 0)] - ss))
    return near <= gap_m


def vigour_mask_width(organ: Organ, views: MaskViews, cfg: VigourConfig | None = None,
                      s0: float | None = None, s1: float | None = None) -> float | None:
    """Mean diameter (m) over ``[s0, s1]`` (default: the vigour window from the cane's base, read over it and the
    ``hidden_step_m`` above it, and further up when that is hidden: ``vigour_samples``): the mean over the views,
    the lowest and highest 10 % left out, of each view's ``width_percentile`` of its samples, every sample first
    brought to the middle of the window along the cane's taper (``width_of_samples``). A segmenter's boundary error
    (a mask a pixel or two too wide or too narrow) changes from view to view: the mean over the views averages it
    out. A cane tapers (some tenths of a millimetre per centimetre near its base): where a view sees only part of
    the window, or only the stretch above it (the parent's wood, a neighbour in front), its widths are those of
    that part, and the taper carries them to the window's. None when fewer than ``min_mask_views`` views measured
    it."""
    return vigour_mask_width_read(organ, views, cfg, s0, s1)[0]


def vigour_mask_width_read(organ: Organ, views: MaskViews, cfg: VigourConfig | None = None,
                           s0: float | None = None, s1: float | None = None
                           ) -> tuple[float | None, tuple[float, float] | None]:
    """``vigour_mask_width`` and, when it had to read the cane above the window and the ``hidden_step_m`` over it,
    the stretch ``(s0, s1)`` of arc length (m, along the axis) it read there (else None)."""
    cfg = cfg or VigourConfig()
    samples, a, b, above = vigour_samples(organ, views, cfg, s0, s1)
    if len(samples) < cfg.min_mask_views:
        return None, None
    return width_of_samples(list(samples.values()), 0.5 * (a + b), cfg.width_percentile, cfg.taper_min_span_m,
                            cfg.taper_max_per_m), above


def vigour_samples(organ: Organ, views: MaskViews, cfg: VigourConfig, s0: float | None = None,
                   s1: float | None = None, step: float = 0.002
                   ) -> tuple[dict[int, tuple[np.ndarray, np.ndarray]], float, float, tuple[float, float] | None]:
    """The width samples per view the mask-width vigour reads (``mask_width_samples``), its window ``(a, b)`` and
    the stretch read beyond the window's ``hidden_step_m`` (None when none was). Over ``[s0, s1]``, or over the
    vigour window and the ``hidden_step_m`` above it, each stretch with its own mask per view (where a neighbour in
    front hides the window in a view, the class mask covering most of the window's projected axis there is the
    neighbour's). When fewer than ``min_mask_views`` views measured those (a neighbour in front of the cane's base in
    every view), the cane is read further up, ``hidden_step_m`` at a time, until that many views have measured it
    or ``hidden_reach_m`` above the window: the taper carries those widths down to the window."""
    a, b = vigour_window(organ, cfg) if s0 is None or s1 is None else (s0, s1)
    edges = dict(occluder_px=cfg.occluder_px, depth_edge_m=cfg.depth_edge_m, depth_edge_px=cfg.depth_edge_px,
                 seen_gap_m=cfg.seen_gap_m)
    samples = mask_width_samples(organ, views, a, b, step, **edges)
    above: tuple[float, float] | None = None
    if cfg.hidden_step_m > 0.0 and (s0 is None or s1 is None):
        lo, hi = b + step, b + cfg.hidden_step_m
        while True:
            for k, (sv, wv) in mask_width_samples(organ, views, lo, hi, step, **edges).items():
                old = samples.get(k)
                samples[k] = (sv, wv) if old is None else (np.concatenate([old[0], sv]), np.concatenate([old[1], wv]))
            if len(samples) >= cfg.min_mask_views or hi >= min(b + cfg.hidden_reach_m, organ.length) - 1e-9:
                break
            lo, hi = hi + step, min(hi + cfg.hidden_step_m, b + cfg.hidden_reach_m)
            above = (b + cfg.hidden_step_m + step, hi)
    return samples, a, b, above


def width_of_samples(samples: Sequence[tuple[np.ndarray, np.ndarray]], at_s: float, percentile: float,
                     taper_min_span_m: float, taper_max_per_m: float = np.inf) -> float:
    """The organ's width (m) at arc length ``at_s`` from its views' width samples (``mask_width_samples``): every
    sample carried to ``at_s`` along the fitted taper (``taper_slope``), each view's ``percentile`` of them, the
    mean over the views with the lowest and highest 10 % left out."""
    slope = taper_slope(samples, taper_min_span_m, taper_max_per_m)
    w = [float(np.percentile(wv - slope * (sv - at_s), percentile)) for sv, wv in samples]
    return float(trim_mean(np.asarray(w), 0.1))


def vigour_profile(organ: Organ, cfg: VigourConfig | None = None) -> float | None:
    """Mean diameter (m) of the organ's diameter profile over the vigour window (a graph built from known
    geometry: no points to measure); None when the profile is unknown."""
    cfg = cfg or VigourConfig()
    a, b = vigour_window(organ, cfg)
    d = [organ.diameter_at(v) for v in np.linspace(a, min(b, organ.length), 11)]
    d = [v for v in d if np.isfinite(v)]
    return float(np.mean(d)) if d else None


def vigour_window(organ: Organ, cfg: VigourConfig) -> tuple[float, float]:
    """The arc lengths of the vigour window: ``from_m`` .. ``to_m`` above where the cane leaves its parent."""
    return organ.base_s + cfg.from_m, organ.base_s + cfg.to_m


def vigour_baseline(organ: Organ, graph: PlantGraph, cfg: VigourConfig | None = None,
                    s0: float | None = None, s1: float | None = None) -> float | None:
    """Mean diameter (m) over ``[s0, s1]`` by the thesis' estimator (module docstring): ``baseline_segments``
    vertical segments, thickness = extent along the row, outliers beyond ``baseline_outlier_iqr`` IQRs removed."""
    cfg = cfg or VigourConfig()
    if s0 is None or s1 is None:
        s0, s1 = vigour_window(organ, cfg)
    idx = window(organ, s0, min(s1, organ.length), cfg.surface_tolerance_m)
    if len(idx) < 8:
        return None
    p = organ.points[idx]
    z = p @ graph.up
    y = p @ graph.row
    edges = np.linspace(z.min(), z.max() + 1e-9, cfg.baseline_segments + 1)
    which = np.clip(np.searchsorted(edges, z, side="right") - 1, 0, cfg.baseline_segments - 1)
    widths = []
    for k in range(cfg.baseline_segments):
        sel = which == k
        if sel.sum() >= 2:
            widths.append(float(y[sel].max() - y[sel].min()))
    if not widths:
        return None
    w = np.array(widths)
    if len(w) >= 4:
        q1, q3 = np.percentile(w, [25, 75])
        k = cfg.baseline_outlier_iqr * (q3 - q1)
        kept = w[(w >= q1 - k) & (w <= q3 + k)]
        w = kept if kept.size else w
    return float(np.mean(w))


def diameter_profile(organ: Organ, graph: PlantGraph, cfg: VigourConfig | None = None) -> np.ndarray:
    """Diameter (m) at each axis vertex by the silhouette estimator over +-2 axis steps (at least +-6 mm); gaps
    are filled from the neighbouring vertices, all NaN when the organ has too few points."""
    cfg = cfg or VigourConfig()
    cum = pl.arc_lengths(organ.axis)
    out = np.full(len(cum), np.nan)
    if len(organ.points) > PROFILE_POINTS:  # an even subsample is plenty for a profile (the cordon has ~10^4)
        keep = np.linspace(0, len(organ.points) - 1, PROFILE_POINTS).astype(int)
        organ = Organ(organ.id, organ.class_name, organ.axis, organ.diameters, points=organ.points[keep],
                      point_views=organ.point_views[keep] if len(organ.point_views) == len(organ.points) else cast(np.ndarray, []))
    idx = window(organ, -np.inf, np.inf, cfg.surface_tolerance_m)
    if len(idx) < 8 or len(cum) < 2:
        return out
    s, off, dist = silhouette_offsets(organ, graph, idx)
    half = max(2.0 * float(np.median(np.diff(cum))), 0.006)
    for i, c in enumerate(cum):
        d = _silhouette_width(s, off, dist, graph, cfg, c - half, c + half)
        if d is not None and d > 0:
            out[i] = d
    if np.isfinite(out).any():
        ok = np.isfinite(out)
        out = np.interp(cum, cum[ok], out[ok])
    return out


# ---------------------------------------------------------------------------------------------- direction, place
def verticality(origin: np.ndarray, end: np.ndarray, up: np.ndarray, row: np.ndarray, alpha_lateral_deg: float,
                alpha_cross_deg: float) -> tuple[bool, tuple[float, float]]:
    """Eq. 4.2: (vertical, (lateral ratio, cross ratio)) of the chord from ``origin`` to ``end``."""
    d = np.asarray(end, float) - np.asarray(origin, float)
    up = pl.unit(up)
    row = pl.unit(np.asarray(row, float) - up * float(np.dot(row, up)))
    cross = np.cross(up, row)
    dz = max(abs(float(d @ up)), 1e-9)
    ratios = (abs(float(d @ row)) / dz, abs(float(d @ cross)) / dz)
    vertical = ratios[0] <= np.tan(np.radians(alpha_lateral_deg)) and ratios[1] <= np.tan(np.radians(alpha_cross_deg))
    return bool(vertical), ratios


#: The stretch of axis (m) above ``verticality_base_skip_m`` whose chord carries the verticality chord's start down
#: to where the cane emerges.
VERTICALITY_BASE_FIT_M = 0.03


def verticality_chord(cane: Organ, length_m: float, base_skip_m: float = 0.0, junction: bool = False
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The chord eq. 4.2 measures: from where the cane emerges (``base_s``) to ``length_m`` along it, or its end
    when shorter; ``length_m`` 0: the whole axis. The start (module docstring): with ``junction`` and a length, the
    cane's ``base_point`` where it has one; otherwise, with ``base_skip_m`` > 0, the axis' chord from ``base_skip_m`` to
    ``base_skip_m + VERTICALITY_BASE_FIT_M`` above it carried straight back down to it (the axis point where the
    cane is too short for that); else the axis point."""
    if length_m <= 0.0:
        start, end = cane.origin, cane.end
        s_start = 0.0
    else:
        s_start = cane.base_s
        start, end = cane.point_at(s_start), cane.point_at(min(cane.length, s_start + length_m))
    if junction and cane.base_point is not None and length_m > 0.0:
        return np.asarray(cane.base_point, float).copy(), end
    s0 = s_start + base_skip_m
    s1 = min(cane.length, s0 + VERTICALITY_BASE_FIT_M)
    if base_skip_m > 0.0 and s1 - s0 >= VERTICALITY_BASE_FIT_M / 3.0:
        a, b = cane.point_at(s0), cane.point_at(s1)
        start = a - pl.unit(b - a) * base_skip_m
    return start, end


def _tube_points(o: Organ, s_from: float, step_m: float, s_to: float | None = None) -> list[np.ndarray]:
    """Rings of points on an organ's surface (its axis and diameter profile) every ``step_m`` from ``s_from`` to
    ``s_to`` (None: its end)."""
    out = []
    for s in np.arange(s_from, (o.length if s_to is None else min(s_to, o.length)) + 1e-9, step_m):
        d = o.diameter_at(float(s))
        r = (d if np.isfinite(d) else 2.0 * o.radius) / 2.0
        if not np.isfinite(r) or r <= 0.0:
            continue
        t = o.tangent_at(float(s))
        u = pl.unit(np.cross(t, [0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.cross(t, [1.0, 0.0, 0.0]))
        v = np.cross(t, u)
        n = max(6, int(np.ceil(2.0 * np.pi * r / step_m)))
        a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        out.append(o.point_at(float(s)) + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v))
    return out


def organ_surface_points(graph: PlantGraph, step_m: float = 0.003,
                         classes: tuple[str, ...] = ("arm", "spur", "cane")) -> np.ndarray:
    """Points all round the surface of the graph's organs of ``classes`` (their axis and diameter profile, from
    where each emerges), every ``step_m`` along and around: the whole wood, where the cameras saw its front half
    (N, 3; base_link, m)."""
    out = []
    for o in graph.organs.values():
        if o.class_name not in classes or len(o.axis) < 2 or o.length <= o.base_s:
            continue
        out.extend(_tube_points(o, o.base_s, step_m))
    return np.vstack(out) if out else np.zeros((0, 3))


def _gone(graph: PlantGraph, organ_id: int, s_cut: float, margin_m: float) -> list[int]:
    """The organs a cut at arc length ``s_cut`` of organ ``organ_id`` surely takes with it: those growing from more
    than ``margin_m`` above it, with all that grows from them."""
    gone: list[int] = []
    for child in graph.children(organ_id):
        if child.parent_s > s_cut + margin_m:
            gone += [child.id, *graph.descendants(child.id)]
    return gone


def _wood(o: Organ) -> bool:
    return o.class_name in ("cordon", "arm", "spur", "cane") and len(o.axis) >= 2 and o.length > o.base_s


ATTACH_MARGIN_M = 0.02  # a child the model attaches this close above a cut may grow from below it: it stays


def removed_surface_points(graph: PlantGraph, organ_id: int, point: np.ndarray, step_m: float = 0.003,
                           gap_m: float = 0.006, attach_margin_m: float = ATTACH_MARGIN_M) -> np.ndarray:
    """Points all round what a cut at ``point`` on organ ``organ_id`` removes, as ``organ_surface_points`` models
    the wood: the organ from ``gap_m`` above the cut to its end, and every organ that grows from more than
    ``attach_margin_m`` above the cut, with all that grows from them (N, 3; base_link, m). The kept wood below the cut
    is not in it, nor a child the model attaches just above it (where a child leaves its parent is known to a
    centimetre or two: one growing from just below the cut stays, and forgetting it would let the jaws into it)."""
    if organ_id not in graph.organs:
        raise ValueError(f"organ_id: {organ_id} is not in the plant graph")
    cut = graph.organs[organ_id]
    if len(cut.axis) < 2:
        return np.zeros((0, 3))
    s_cut = float(cut.closest(np.asarray(point, float))[0])
    out = _tube_points(cut, s_cut + gap_m, step_m)
    for oid in _gone(graph, organ_id, s_cut, attach_margin_m):
        o = graph.organs[oid]
        if o.class_name in ("arm", "spur", "cane") and _wood(o):
            out.extend(_tube_points(o, o.base_s, step_m))
    return np.vstack(out) if out else np.zeros((0, 3))


def kept_surface_points(graph: PlantGraph, organ_id: int, point: np.ndarray, radius_m: float, step_m: float = 0.003,
                        gap_m: float = 0.006, attach_margin_m: float = ATTACH_MARGIN_M) -> np.ndarray:
    """Points all round the wood a cut at ``point`` on organ ``organ_id`` leaves standing, within ``radius_m`` of
    the point: the organ below ``gap_m`` above the cut, and every other organ of the cordon, arms, spurs and canes
    that it does not take with it (``removed_surface_points``' complement; N, 3, base_link, m). A cut forgets the
    perceived wood nearer to what it removed than to this (``PerceivedScene.forget_cut``)."""
    if organ_id not in graph.organs:
        raise ValueError(f"organ_id: {organ_id} is not in the plant graph")
    p = np.asarray(point, float)
    cut = graph.organs[organ_id]
    s_cut = float(cut.closest(p)[0]) if len(cut.axis) >= 2 else 0.0
    gone = set(_gone(graph, organ_id, s_cut, attach_margin_m))
    out: list[np.ndarray] = []
    for o in graph.organs.values():
        if o.id in gone or not _wood(o):
            continue
        if o.id == organ_id:
            rings = _tube_points(o, o.base_s, step_m, s_to=s_cut + gap_m)
        else:
            if float(o.closest(p)[1]) > radius_m + 2.0 * o.radius:
                continue
            rings = _tube_points(o, o.base_s, step_m)
        out.extend(r[np.linalg.norm(r - p, axis=1) <= radius_m] for r in rings)
    return np.vstack(out) if out else np.zeros((0, 3))


def location_angle(root: Organ, cordon: Organ, up: np.ndarray, probe_m: float) -> float:
    """Angle (deg) between the vertical and the root's direction across the cordon axis (0: straight up)."""
    axis_t = cordon.tangent_at(root.parent_s, span=0.02)
    s_probe = min(root.length, root.base_s + probe_m) if root.base_s > 0 else min(root.length, 2.0 * probe_m)
    d = root.point_at(s_probe) - root.origin
    d = d - axis_t * float(d @ axis_t)
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        return 90.0
    return float(np.degrees(np.arccos(np.clip(float(d @ pl.unit(up)) / n, -1.0, 1.0))))


def location(root: Organ, cordon: Organ, up: np.ndarray, cfg: AssessmentConfig | None = None) -> str:
    """Eq. 4.1 in 3D: dorsal, intermediate or ventral (module docstring)."""
    cfg = cfg or AssessmentConfig()
    angle = location_angle(root, cordon, up, cfg.location_probe_m)
    if angle <= cfg.alpha_dorsal_deg / 2.0:
        return "dorsal"
    if angle >= 180.0 - cfg.alpha_ventral_deg / 2.0:
        return "ventral"
    return "intermediate"


def spacing(origin: np.ndarray, neighbours: Sequence[np.ndarray], aggregate: str = "min") -> float | None:
    """Eq. 4.4 over the given adjacent origins (at most the previous and the next region); None without any."""
    if not neighbours:
        return None
    d = [float(np.linalg.norm(np.asarray(origin, float) - np.asarray(n, float))) for n in neighbours]
    return min(d) if aggregate == "min" else max(d)


def leave_s(axis: np.ndarray, parent_axis: np.ndarray, parent_radius: float | np.ndarray) -> float:
    """Arc length along ``axis`` where it first lies outside the parent's surface (the organ's base); 0 when
    the parent is unknown. ``parent_radius`` may be one value or one per parent vertex."""
    a = np.asarray(axis, float)
    if len(a) < 2:
        return 0.0
    dense = pl.resample(a, 0.001)
    sp, d, _ = pl.closest(parent_axis, dense)
    r = np.asarray(parent_radius, float)
    rr = np.full(len(dense), float(r)) if r.ndim == 0 else np.interp(sp, pl.arc_lengths(parent_axis), r)
    out = np.flatnonzero(d >= rr)
    cum = pl.arc_lengths(dense)
    return float(cum[out[0]]) if out.size else float(cum[-1])
