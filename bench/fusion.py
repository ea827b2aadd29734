"""The fusion benchmark: scan pruning regions of procedural vines and score the fused cloud against the truth.

``bench_fusion(regions, seed)`` walks the pruning regions of procedural vines (vine seeds ``seed * 1000 + k``,
every region of a vine in order, until ``regions`` are scanned). For each region it:

1. places ``n_views`` cameras on the thesis' square scan (``sim_hw.scan_views``: yaw +-10 deg, pitch +-5 deg
   around the region target at ``distance_m``), expressed in ``base_link``;
2. renders each view (848x480 by default) with the D405 depth noise, and segments it with the oracle
   segmenter at the ``noise`` preset (thesis Table 4.4 / 4.7 by default);
3. records each frame with a *measured* pose: the true ``T_base_camera`` composed with an injected error of
   ``pose_error_mm`` along a random direction and ``pose_error_deg`` about a random axis (camera frame);
4. fuses the views (timed), fuses each view alone (for the single-view recall), and registers the same views
   with the pairwise strategy (timed, for the speed-up);
5. scores everything against the truth: the renderer's true class / organ id / true depth of the pixel each
   fused point came from (the cloud keeps its provenance), the true camera poses and the vine's true nodes.

Metrics (JSON fields):

- ``fuse_s_median``: median over regions of the wall time of ``fuse_views`` on the region's views (s).
- ``point_class_accuracy``: over all fused points of all regions, the fraction whose class is the true class of
  the surface at the pixel it was measured from (a point from a background pixel is wrong).
- ``instance_purity``: mean over fused instances with at least ``min_scored_points`` points of the fraction of
  the instance's points that belong to its most frequent true organ (background counting as one "organ").
- ``instance_completeness``: mean over true organs with at least ``min_scored_points`` fused points of the
  fraction of those points that lie in the organ's most frequent fused instance (unassigned points count against).
- ``node_recall_fused``: over the true nodes of the scanned regions (nodes on the region's own canes) that are
  visible in at least one view (``min_visible_px`` pixels with true depth inside the D405 range), the fraction
  matched to a fused node instance whose centroid lies within ``node_match_m`` of the node's centre
  (one-to-one, closest pairs first).
- ``node_recall_single_view``: the same, with the same denominator, for the fusion of one view alone, averaged
  over the views of each region (pooled over regions).
- ``node_precision_fused``: fused node instances matched (same rule) to any true node of the vine.
- ``pose_error_mm_before`` / ``pose_error_mm_after``: mean over the views (after: the accepted views) of the RMS
  distance between where the measured (resp. registered) pose and the true pose put the view's vine points (true
  depth of its organ pixels in the D405 range, every 7th pixel), in mm: the pose error as fusion suffers it, at
  the scene, comparable with the voxel size.
- ``pose_error_mm_after_relative``: the same once the best common rigid motion of the scan's registered poses is
  removed: the registration's own error. The rest of ``pose_error_mm_after`` is the mean of the arm's errors,
  which no registration can observe (about the per-view error over sqrt(views)).
- ``camera_error_mm_*`` / ``camera_error_deg_*``: distance of the camera centre from the true one (mm) and
  rotation angle (deg), before and after. The camera sits 0.3 m from what it sees, so a rotation error the scene
  cannot pin down moves the centre several times more than it moves the scene points.
- ``pairwise_speedup``: total time of pairwise multiway registration (all pairs, Open3D tutorial) over the total
  time of chain-plus-loop registration, on the same registration clouds; ``pairwise_pose_error_mm`` its
  ``pose_error_mm_after``.
- ``point_error_mm_median`` / ``_p90``: distance of a fused point from the true surface point of its pixel (mm):
  depth noise and pose error together.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import cast

import numpy as np

from mission.segmenters import choose_segmenter
from perception.config import FusionConfig, SegmenterConfig
from perception.fusion import FusionResult, fuse_views, prepare_scan
from perception.registration import RegistrationReport, register_views, rigid_fit
from perception.segmenter import Segmenter
from perception.types import CameraIntrinsics, Instance, RGBDFrame
from sim_hw.config import SimConfig
from sim_hw.config_oracle import SegmentationNoiseConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.scan_views import square_scan_views
from sim_hw.sim import truth_params
from sim_hw.views import region_target
from sim_hw.vine import RegionTruth, Vine
from sim_hw.world import base_transform


@dataclass
class RegionScan:
    """The views of one scanned region: frames with measured poses, their instances, and the truth."""

    vine: Vine
    region: RegionTruth
    frames: list[RGBDFrame]
    instances: list[list[Instance]]
    T_base_camera_true: list[np.ndarray]
    T_world_base: np.ndarray


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def pose_perturbation(rng: np.random.Generator, mm: float, deg: float) -> np.ndarray:
    """A camera-frame perturbation: ``mm`` along a random direction, ``deg`` about a random axis."""
    D = np.eye(4)
    D[:3, :3] = _rotation(rng.normal(size=3), np.radians(deg))
    t = rng.normal(size=3)
    D[:3, 3] = t / np.linalg.norm(t) * mm / 1000.0
    return D


def scan_region(vine: Vine, renderer: VineRenderer, region: RegionTruth, T_world_base: np.ndarray,
                K: CameraIntrinsics, sim: SimConfig, segmenter: Segmenter, rng: np.random.Generator,
                distance_m: float = 0.30, n_views: int = 12, pose_error_mm: float = 5.0,
                pose_error_deg: float = 1.0) -> RegionScan:
    """Render, segment and pose-perturb the square scan of one region (see the module docstring)."""
    T_base_world = np.linalg.inv(T_world_base)
    frames, instances, truth = [], [], []
    for k, T_world_camera in enumerate(square_scan_views(region_target(region), distance_m, n_views)):
        res = renderer.render(T_world_camera, K, rng)
        depth = apply_depth_noise(res.depth_m, res.cos_incidence, res.radius_m, K.fx, sim.depth_noise, rng)
        T_true = T_base_world @ T_world_camera
        T_meas = T_true @ pose_perturbation(rng, pose_error_mm, pose_error_deg) if pose_error_mm or pose_error_deg else T_true
        frame = RGBDFrame(res.rgb, depth, K, T_meas, k * sim.camera.frame_period_s,
                          extras={"class_ids": res.class_ids, "instance_ids": res.instance_ids,
                                  "depth_true_m": res.depth_m})
        frames.append(frame)
        instances.append(segmenter.segment(frame))
        truth.append(T_true)
    return RegionScan(vine, region, frames, instances, truth, T_world_base)


# ---------------------------------------------------------------------------------------------- scoring
def _truth_at(scan: RegionScan, view: np.ndarray, pixel: np.ndarray, key: str) -> np.ndarray:
    out = np.zeros(len(view), scan.frames[0].extras[key].dtype if scan.frames else np.int64)
    for k in np.unique(view):
        sel = view == k
        out[sel] = scan.frames[int(k)].extras[key].reshape(-1)[pixel[sel]]
    return out


def true_points(scan: RegionScan, view: np.ndarray, pixel: np.ndarray) -> np.ndarray:
    """The true base_link position of each point's source pixel (true depth, true pose); NaN without depth."""
    out = np.full((len(view), 3), np.nan)
    for k in np.unique(view):
        sel = view == k
        f = scan.frames[int(k)]
        K = f.intrinsics
        px = pixel[sel]
        z = f.extras["depth_true_m"].reshape(-1)[px].astype(float)
        u, v = px % K.width, px // K.width
        p = np.column_stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z])
        T = scan.T_base_camera_true[int(k)]
        q = p @ T[:3, :3].T + T[:3, 3]
        q[z <= 0] = np.nan
        out[sel] = q
    return out


def _greedy_match(a: np.ndarray, b: np.ndarray, tol: float) -> list[tuple[int, int]]:
    """One-to-one pairs (i, j) with ||a_i - b_j|| <= tol, closest pairs first."""
    if len(a) == 0 or len(b) == 0:
        return []
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    pairs = []
    used_a, used_b = set(), set()
    for i, j in zip(*np.unravel_index(np.argsort(d, axis=None), d.shape), strict=True):
        if d[i, j] > tol:
            break
        if i in used_a or j in used_b:
            continue
        used_a.add(int(i))
        used_b.add(int(j))
        pairs.append((int(i), int(j)))
    return pairs


def node_centres_base(vine: Vine, node_ids: list[int], T_world_base: np.ndarray) -> np.ndarray:
    """Centre of each node swelling (the middle of its polyline) in base_link."""
    T = np.linalg.inv(T_world_base)
    pts = np.array([vine.organs[n].points[len(vine.organs[n].points) // 2] for n in node_ids]).reshape(-1, 3)
    return pts @ T[:3, :3].T + T[:3, 3]


def visible_nodes(scan: RegionScan, node_ids: list[int], min_px: int, depth_range: tuple[float, float]) -> list[int]:
    """The nodes showing at least ``min_px`` pixels with true depth in range in at least one view."""
    wanted = np.array(node_ids, np.int64)
    seen = np.zeros(len(wanted), bool)
    for f in scan.frames:
        ids = f.extras["instance_ids"]
        d = f.extras["depth_true_m"]
        ok = (d >= depth_range[0]) & (d <= depth_range[1])
        counts = np.bincount(ids[ok].reshape(-1).astype(np.int64), minlength=int(wanted.max(initial=0)) + 1)
        seen |= counts[wanted] >= min_px
    return [int(n) for n, s in zip(wanted, seen, strict=True) if s]


def node_matches(result: FusionResult, centres: np.ndarray, tol: float) -> int:
    nodes = [i.centroid for i in result.instances_of("node")]
    return len(_greedy_match(centres, np.array(nodes).reshape(-1, 3), tol))


def view_points_camera(frame: RGBDFrame, depth_range: tuple[float, float], stride: int = 7) -> np.ndarray:
    """Camera-frame points of the vine in a view (true depth of organ pixels in range, every ``stride``-th)."""
    K = frame.intrinsics
    z = frame.extras["depth_true_m"].reshape(-1)
    ok = (frame.extras["class_ids"].reshape(-1) > 0) & (z >= depth_range[0]) & (z <= depth_range[1])
    px = np.flatnonzero(ok)[::stride]
    u, v, zz = px % K.width, px // K.width, z[px].astype(float)
    return np.column_stack([(u - K.cx) * zz / K.fx, (v - K.cy) * zz / K.fy, zz])


def pose_error(T: np.ndarray, T_true: np.ndarray, p_cam: np.ndarray) -> tuple[float, float, float]:
    """Errors of a camera pose: RMS displacement of the view's scene points (mm), camera centre (mm), rotation (deg)."""
    a = p_cam @ T[:3, :3].T + T[:3, 3]
    b = p_cam @ T_true[:3, :3].T + T_true[:3, 3]
    scene = 1000.0 * float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1)))) if len(p_cam) else float("nan")
    centre = 1000.0 * float(np.linalg.norm(T[:3, 3] - T_true[:3, 3]))
    R = T_true[:3, :3].T @ T[:3, :3]
    return scene, centre, float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def registered_pose_errors(report: RegistrationReport, scan: RegionScan,
                           points: list[np.ndarray]) -> list[tuple[float, float, float]]:
    """``pose_error`` of every accepted view's registered pose."""
    return [pose_error(v.T_base_camera, scan.T_base_camera_true[v.view], points[v.view])
            for v in report.views if v.accepted and v.T_base_camera is not None]


def relative_pose_errors(report: RegistrationReport, scan: RegionScan, points: list[np.ndarray]) -> list[float]:
    """Scene displacement (mm) of the accepted views once the best common rigid motion is removed.

    No registration can observe where the whole scan sits (it only aligns the views to each other), so this
    is the registration's own error; the difference with the absolute error is the mean of the arm's errors.
    """
    acc = [v for v in report.views if v.accepted and v.T_base_camera is not None and len(points[v.view])]
    if not acc:
        return []
    a = [points[v.view] @ cast(np.ndarray, v.T_base_camera)[:3, :3].T + cast(np.ndarray, v.T_base_camera)[:3, 3]
         for v in acc]
    b = [points[v.view] @ scan.T_base_camera_true[v.view][:3, :3].T + scan.T_base_camera_true[v.view][:3, 3] for v in acc]
    G = rigid_fit(np.vstack(a), np.vstack(b))
    return [1000.0 * float(np.sqrt(np.mean(np.sum((x @ G[:3, :3].T + G[:3, 3] - y) ** 2, axis=1))))
            for x, y in zip(a, b, strict=True)]


@dataclass
class RegionScore:
    """The raw counts and errors of one region; ``bench_fusion`` pools them."""

    fuse_s: float
    points: int
    class_correct: int
    purity: list[float]
    completeness: list[float]
    nodes_visible: int
    nodes_fused: int
    nodes_single: list[int]
    node_instances: int
    node_instances_true: int
    pose_after: list[tuple[float, float, float]]
    pose_before: list[tuple[float, float, float]]
    pose_relative: list[float]
    point_error_mm: np.ndarray
    accepted: int
    loop_closed: bool
    instances: int


def score_region(scan: RegionScan, result: FusionResult, single: list[FusionResult], min_scored_points: int = 10,
                 node_match_m: float = 0.02, min_visible_px: int = 20,
                 depth_range: tuple[float, float] = (0.07, 0.50)) -> RegionScore:
    """Score one region's fusion against the truth (definitions in the module docstring)."""
    c = result.cloud
    true_cls = _truth_at(scan, c.view, c.pixel, "class_ids").astype(np.int64)
    true_org = _truth_at(scan, c.view, c.pixel, "instance_ids").astype(np.int64)
    purity = []
    for inst in result.instances:
        if inst.points < min_scored_points:
            continue
        org = true_org[c.instance == inst.id]
        purity.append(float(np.bincount(org).max()) / len(org))
    completeness = []
    for o in np.unique(true_org[true_org > 0]):
        sel = true_org == o
        if sel.sum() < min_scored_points:
            continue
        ins = c.instance[sel]
        ins = ins[ins >= 0]
        completeness.append(float(np.bincount(ins).max()) / float(sel.sum()) if ins.size else 0.0)
    sub = [scan.region.root, *scan.vine.descendants(scan.region.root)]
    region_nodes = [o for o in sub if scan.vine.organs[o].kind == "node"]
    vis = visible_nodes(scan, region_nodes, min_visible_px, depth_range)
    centres = node_centres_base(scan.vine, vis, scan.T_world_base)
    all_nodes = [o.id for o in scan.vine.of_kind("node")]
    fused_nodes = np.array([i.centroid for i in result.instances_of("node")]).reshape(-1, 3)
    any_match = _greedy_match(fused_nodes, node_centres_base(scan.vine, all_nodes, scan.T_world_base), node_match_m)
    points = [view_points_camera(f, depth_range) for f in scan.frames]
    before = [pose_error(f.T_base_camera, t, p) for f, t, p in zip(scan.frames, scan.T_base_camera_true, points, strict=True)]
    err = 1000.0 * np.linalg.norm(c.points - true_points(scan, c.view, c.pixel), axis=1)
    return RegionScore(
        fuse_s=result.timings["total"], points=len(c), class_correct=int(np.count_nonzero(true_cls == c.class_id)),
        purity=purity, completeness=completeness, nodes_visible=len(vis),
        nodes_fused=node_matches(result, centres, node_match_m),
        nodes_single=[node_matches(r, centres, node_match_m) for r in single],
        node_instances=len(fused_nodes), node_instances_true=len(any_match),
        pose_after=registered_pose_errors(result.registration, scan, points), pose_before=before,
        pose_relative=relative_pose_errors(result.registration, scan, points), point_error_mm=err[np.isfinite(err)],
        accepted=len(result.registration.accepted), loop_closed=result.registration.loop_closed,
        instances=len(result.instances))


def _mean(xs: list[float]) -> float | None:
    xs = [x for x in xs if np.isfinite(x)]
    return round(float(np.mean(xs)), 4) if xs else None


def _ratio(num: float, den: float) -> float | None:
    return round(num / den, 4) if den else None


def bench_fusion(regions: int = 20, seed: int = 0, sim: SimConfig | None = None, fusion: FusionConfig | None = None,
                 noise: SegmentationNoiseConfig | str = "thesis", distance_m: float = 0.30, n_views: int = 12,
                 pose_error_mm: float = 5.0, pose_error_deg: float = 1.0, pairwise: bool = True,
                 node_match_m: float = 0.02, min_scored_points: int = 10, min_visible_px: int = 20,
                 segmenter: SegmenterConfig | None = None) -> dict:
    """Scan ``regions`` pruning regions and return the figures of the module docstring as one JSON-ready dict.

    ``sim`` gives the camera (848x480 by default), depth noise and procedural vine parameters; ``fusion`` the
    fusion parameters (defaults: ``FusionConfig()``); ``noise`` the oracle's noise model or a preset name
    (``perfect``, ``thesis``, ``light_pruning``); ``segmenter`` the organ network (``model:FILE``) instead of the
    oracle. Deterministic in its arguments except for the timings.
    """
    if regions < 1:
        raise ValueError(f"regions: expected at least 1, got {regions}")
    sim = sim or SimConfig()
    cfg = fusion or FusionConfig()
    noise_cfg = SegmentationNoiseConfig.preset(noise) if isinstance(noise, str) else noise
    K = intrinsics_from_config(sim.camera)
    T_world_base = base_transform(sim.base)
    depth_range = (cfg.view.min_depth_m, cfg.view.max_depth_m)
    rng = np.random.default_rng(seed)
    pair_cfg = cfg.model_copy(deep=True)
    pair_cfg.registration.strategy = "pairwise"
    single_cfg = cfg.model_copy(deep=True)  # one view cannot confirm an instance in a second view
    single_cfg.clustering.min_instance_views = 1
    scores: list[RegionScore] = []
    chain_s: list[float] = []
    pair_s: list[float] = []
    pair_scene: list[float] = []
    t_start = time.perf_counter()
    vine_k = 0
    while len(scores) < regions:
        vine = generate_vine(sim.procedural, seed * 1000 + vine_k)
        vine_k += 1
        renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
        vine_seed = seed * 1000 + vine_k
        seg = choose_segmenter(segmenter or SegmenterConfig(),  # an oracle per vine: its draws are per organ
                               lambda: OracleSegmenter(noise_cfg, seed=vine_seed))  # noqa: B023 (called at once)
        for region in vine.region_truth(truth_params(sim)):
            if len(scores) >= regions:
                break
            scan = scan_region(vine, renderer, region, T_world_base, K, sim, seg, rng, distance_m, n_views,
                               pose_error_mm, pose_error_deg)
            result = fuse_views(scan.frames, scan.instances, cfg)
            single = [fuse_views([f], [i], single_cfg) for f, i in zip(scan.frames, scan.instances, strict=True)]
            scores.append(score_region(scan, result, single, min_scored_points, node_match_m, min_visible_px,
                                       depth_range))
            if pairwise:  # both strategies on the same registration clouds
                prepared = prepare_scan(scan.frames, scan.instances, cfg)
                poses = [f.T_base_camera for f in scan.frames]
                chain = register_views(prepared.registration_clouds, cfg, poses)
                pair = register_views(prepared.registration_clouds, pair_cfg, poses)
                chain_s.append(chain.time_s)
                pair_s.append(pair.time_s)
                points = [view_points_camera(f, depth_range) for f in scan.frames]
                pair_scene.extend(e[0] for e in registered_pose_errors(pair, scan, points))
    points_total = sum(s.points for s in scores)
    visible = sum(s.nodes_visible for s in scores)
    single_matched = sum(float(np.mean(s.nodes_single)) for s in scores if s.nodes_single)
    err = np.concatenate([s.point_error_mm for s in scores])
    after = [e for s in scores for e in s.pose_after]
    before = [e for s in scores for e in s.pose_before]
    return {
        "bench": "fusion",
        "segmenter": (segmenter or SegmenterConfig()).source,
        "regions": len(scores),
        "vines": vine_k,
        "seed": seed,
        "views": n_views,
        "width": K.width,
        "height": K.height,
        "voxel_mm": round(cfg.voxel_size_m * 1000.0, 3),
        "noise": noise if isinstance(noise, str) else "custom",
        "fuse_s_median": round(statistics.median(s.fuse_s for s in scores), 4),
        "fuse_s_max": round(max(s.fuse_s for s in scores), 4),
        "point_class_accuracy": _ratio(sum(s.class_correct for s in scores), points_total),
        "instance_purity": _mean([p for s in scores for p in s.purity]),
        "instance_completeness": _mean([p for s in scores for p in s.completeness]),
        "node_recall_single_view": _ratio(single_matched, visible),
        "node_recall_fused": _ratio(sum(s.nodes_fused for s in scores), visible),
        "node_precision_fused": _ratio(sum(s.node_instances_true for s in scores), sum(s.node_instances for s in scores)),
        "nodes_visible": visible,
        "pose_error_mm_before": _mean([e[0] for e in before]),
        "pose_error_mm_after": _mean([e[0] for e in after]),
        "pose_error_mm_after_relative": _mean([e for s in scores for e in s.pose_relative]),
        "camera_error_mm_before": _mean([e[1] for e in before]),
        "camera_error_mm_after": _mean([e[1] for e in after]),
        "camera_error_deg_before": _mean([e[2] for e in before]),
        "camera_error_deg_after": _mean([e[2] for e in after]),
        "pairwise_speedup": _ratio(sum(pair_s), sum(chain_s)) if pairwise else None,
        "pairwise_pose_error_mm": _mean(pair_scene) if pairwise else None,
        "registration_s_median": round(statistics.median(chain_s), 4) if chain_s else None,
        "pairwise_registration_s_median": round(statistics.median(pair_s), 4) if pair_s else None,
        "views_accepted_mean": round(float(np.mean([s.accepted for s in scores])), 3),
        "loop_closed_fraction": round(float(np.mean([s.loop_closed for s in scores])), 3),
        "points_median": int(statistics.median(s.points for s in scores)),
        "instances_median": int(statistics.median(s.instances for s in scores)),
        "point_error_mm_median": round(float(np.median(err)), 3) if err.size else None,
        "point_error_mm_p90": round(float(np.percentile(err, 90)), 3) if err.size else None,
        "pose_error_injected": {"mm": pose_error_mm, "deg": pose_error_deg},
        "targets": {"fuse_s_median": 1.5, "node_recall_fused": 0.95, "point_class_accuracy": 0.95,
                    "instance_purity": 0.9, "pose_error_mm_after": 3.0},
        "wall_s": round(time.perf_counter() - t_start, 1),
    }
