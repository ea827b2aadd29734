"""Multi-view fusion: the segmented RGB-D views of a pruning region become one instance-labelled cloud.

``fuse_views(frames, instances_per_frame, config) -> FusionResult`` runs, for a scan of ``n`` views:

1. per-view processing (``view_processing``): masks merged, filtered, depth kept inside them and in range;
2. back-projection (``backprojection``) into Open3D tensor clouds in ``base_link`` (class, score, per-view
   instance, view, pixel attributes) through each frame's ``T_base_camera``;
3. registration (``registration``): ICP chain + loop closure + pose-graph optimisation, views rejected on
   fitness or on too large a correction;
4. association of per-view instances into global instances by 3D IoU (``clustering``);
5. merging by point selection (``merging``): one point per voxel, the most confident;
6. DBSCAN for the points left without instance evidence (``clustering``).

It never raises on bad data (no masks, empty or NaN depth, a single view, every view rejected): the result is
then an empty or partial cloud and the report says why. It raises ``ValueError`` only on misuse (frames and
instance lists of different lengths, masks of the wrong shape).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import open3d as o3d

from perception.backprojection import (
    backproject,
    cloud_arrays,
    empty_cloud,
    make_cloud,
    pixels_to_camera,
    transform_points,
)
from perception.clustering import UNASSIGNED, associate_instances, cluster_unassigned
from perception.config import FusionConfig
from perception.merging import select_by_score
from perception.registration import RegistrationCloud, RegistrationReport, register_views, registration_cloud
from perception.types import CLASS_IDS, ORGAN_CLASSES, Instance, RGBDFrame
from perception.view_processing import ProcessedView, ViewStats, process_view, scene_pixels

CLASS_NAMES: dict[int, str] = {v: k for k, v in CLASS_IDS.items()}
_DROPPED = -2  # points of global instances dropped by min_instance_views (they are not re-clustered)


@dataclass
class VineCloud:
    """The fused cloud of a scan, in ``base_link``; every array has one entry per point.

    ``class_id``: ``perception.types.CLASS_IDS``; ``score``: segmenter confidence of the kept point;
    ``instance``: global instance id (index into ``FusionResult.instances``), -1 when unassigned;
    ``view`` / ``pixel``: provenance, the view and flat pixel (``v * width + u``) the point was measured at.
    """

    points: np.ndarray  # (N, 3) float64, m
    class_id: np.ndarray  # (N,) uint8
    score: np.ndarray  # (N,) float32
    instance: np.ndarray  # (N,) int32
    view: np.ndarray  # (N,) int32
    pixel: np.ndarray  # (N,) int32

    def __len__(self) -> int:
        return int(len(self.points))

    @classmethod
    def empty(cls) -> VineCloud:
        return cls(np.zeros((0, 3)), np.zeros(0, np.uint8), np.zeros(0, np.float32), np.zeros(0, np.int32),
                   np.zeros(0, np.int32), np.zeros(0, np.int32))

    def of_class(self, name: str) -> np.ndarray:
        """Boolean mask of the points of one organ class."""
        return self.class_id == CLASS_IDS[name]

    def to_open3d(self) -> o3d.t.geometry.PointCloud:
        """A tensor point cloud with the attributes ``class``, ``score``, ``instance``, ``view``, ``pixel``."""
        return make_cloud(self.points, **{"class": self.class_id, "score": self.score, "instance": self.instance,
                                          "view": self.view, "pixel": self.pixel})


@dataclass
class FusedInstance:
    """One organ instance of the fused cloud.

    ``sources``: the per-view instances associated into it, as ``(view, per-view instance index)``; empty for an
    instance made by the DBSCAN fallback (``from_clustering``). ``views``: views that contributed kept points.
    """

    id: int
    class_name: str
    points: int
    centroid: np.ndarray
    bbox_min: np.ndarray
    bbox_max: np.ndarray
    score: float  # mean score of its points
    views: tuple[int, ...]
    sources: tuple[tuple[int, int], ...] = ()
    from_clustering: bool = False

    def to_json(self) -> dict:
        return {"id": self.id, "class": self.class_name, "points": self.points,
                "centroid_m": [round(float(v), 5) for v in self.centroid],
                "extent_m": [round(float(v), 5) for v in self.bbox_max - self.bbox_min],
                "score": round(self.score, 4), "views": list(self.views), "from_clustering": self.from_clustering}


@dataclass
class FusionResult:
    """The fused cloud, its instances, the registration report, per-view statistics and timings (s)."""

    cloud: VineCloud
    instances: list[FusedInstance]
    registration: RegistrationReport
    views: list[ViewStats]
    timings: dict[str, float] = field(default_factory=dict)
    association_merges: int = 0
    unassigned_points: int = 0
    warnings: list[str] = field(default_factory=list)
    # Every surface the accepted views saw, segmented or not (their fine registration clouds, registered; base_link):
    # what the planning scene needs where the segmenter missed an organ.
    scene_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def instances_of(self, name: str) -> list[FusedInstance]:
        return [i for i in self.instances if i.class_name == name]

    def to_json(self) -> dict:
        """A JSON-ready summary (no per-point arrays)."""
        per_class = {c: int(np.count_nonzero(self.cloud.class_id == CLASS_IDS[c])) for c in ORGAN_CLASSES}
        return {
            "points": len(self.cloud),
            "points_per_class": per_class,
            "instances": len(self.instances),
            "instances_per_class": {c: len(self.instances_of(c)) for c in ORGAN_CLASSES},
            "unassigned_points": self.unassigned_points,
            "association_merges": self.association_merges,
            "registration": self.registration.to_json(),
            "views": [v.to_json() for v in self.views],
            "timings_s": {k: round(v, 4) for k, v in self.timings.items()},
            "warnings": self.warnings,
        }


def _check_inputs(frames: Sequence[RGBDFrame], instances_per_frame: Sequence[Sequence[Instance]]) -> None:
    if len(frames) != len(instances_per_frame):
        raise ValueError(f"fuse_views: {len(frames)} frames but {len(instances_per_frame)} instance lists")
    for k, f in enumerate(frames):
        if not isinstance(f, RGBDFrame):
            raise ValueError(f"fuse_views: frames[{k}] is a {type(f).__name__}, not an RGBDFrame")


def _instances(cloud: VineCloud, gid_class: dict[int, int], sources: dict[int, list[tuple[int, int]]],
               clustered: set[int]) -> tuple[VineCloud, list[FusedInstance]]:
    """Number the instances that kept points densely and describe each one."""
    inst = cloud.instance.astype(np.int64)
    present = np.unique(inst[inst >= 0])
    remap = np.full(int(present.max(initial=-1)) + 2, UNASSIGNED, np.int64)
    out: list[FusedInstance] = []
    order = np.argsort(inst, kind="stable")
    sorted_inst = inst[order]
    for new_id, g in enumerate(present):
        remap[g] = new_id
        lo, hi = np.searchsorted(sorted_inst, [g, g + 1])
        idx = order[lo:hi]
        p = cloud.points[idx]
        cid = gid_class.get(int(g), int(np.bincount(cloud.class_id[idx]).argmax()))
        out.append(FusedInstance(new_id, CLASS_NAMES[cid], int(len(idx)), p.mean(axis=0), p.min(axis=0), p.max(axis=0),
                                 float(cloud.score[idx].mean()), tuple(int(v) for v in np.unique(cloud.view[idx])),
                                 tuple(sources.get(int(g), ())), int(g) in clustered))
    new_inst = np.where(inst >= 0, remap[np.maximum(inst, 0)], UNASSIGNED).astype(np.int32)
    return VineCloud(cloud.points, cloud.class_id, cloud.score, new_inst, cloud.view, cloud.pixel), out


@dataclass
class PreparedScan:
    """Steps 1-2 of fusion for every view, plus the down-sampled clouds registration works on.

    ``clouds[k]``: view k back-projected into ``base_link`` through the arm's pose (a tensor cloud with the fusion
    attributes); ``registration_clouds[k]``: its ICP clouds, None when the view has no points.
    """

    frames: list[RGBDFrame]
    views: list[ProcessedView]
    clouds: list[o3d.t.geometry.PointCloud]
    registration_clouds: list[RegistrationCloud | None]
    timings: dict[str, float] = field(default_factory=dict)


def prepare_scan(frames: Sequence[RGBDFrame], instances_per_frame: Sequence[Sequence[Instance]],
                 config: FusionConfig | None = None) -> PreparedScan:
    """Per-view processing, back-projection and the registration clouds of every view of a scan."""
    cfg = config or FusionConfig()
    _check_inputs(frames, instances_per_frame)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    views = [process_view(f, list(inst), cfg.view, k)
             for k, (f, inst) in enumerate(zip(frames, instances_per_frame, strict=True))]
    timings["view_processing"] = time.perf_counter() - t
    t = time.perf_counter()
    clouds = [backproject(v) for v in views]
    timings["backprojection"] = time.perf_counter() - t
    t = time.perf_counter()
    reg_clouds: list[RegistrationCloud | None] = []
    for k, (v, c) in enumerate(zip(views, clouds, strict=True)):
        if cfg.registration.points == "scene":
            K = v.frame.intrinsics
            px, depth = scene_pixels(v.frame, cfg.view, cfg.m(cfg.registration.edge_jump_voxels))
            pos = transform_points(v.frame.T_base_camera, pixels_to_camera(px, depth, K.width, K.fx, K.fy, K.cx, K.cy))
        else:
            pos = c.point.positions.numpy()
        reg_clouds.append(registration_cloud(k, pos, cfg) if len(pos) else None)
    timings["registration_prep"] = time.perf_counter() - t
    return PreparedScan(list(frames), views, clouds, reg_clouds, timings)


def fuse_prepared(scan: PreparedScan, config: FusionConfig | None = None,
                  registration: RegistrationReport | None = None) -> FusionResult:
    """Steps 3-6 of fusion on a prepared scan; ``registration`` reuses a report instead of registering again."""
    cfg = config or FusionConfig()
    frames = scan.frames
    timings = dict(scan.timings)
    warnings: list[str] = []
    t_all = time.perf_counter()
    report = registration or register_views(scan.registration_clouds, cfg, [f.T_base_camera for f in frames])
    timings["registration"] = report.time_s if registration is None else 0.0
    if not frames:
        warnings.append("no views")
    elif not report.accepted:
        warnings.append("no view was accepted by registration: " + ", ".join(
            f"view {v.view}: {v.reason}" for v in report.views))

    t = time.perf_counter()
    accepted = report.accepted
    parts = {k: cloud_arrays(scan.clouds[k]) for k in accepted}
    for k in accepted:
        C = report.correction(k)
        if not np.allclose(C, np.eye(4)):
            parts[k]["positions"] = transform_points(C, parts[k]["positions"])
    cat = ({name: np.concatenate([parts[k][name] for k in accepted]) for name in parts[accepted[0]]} if parts
           else cloud_arrays(empty_cloud()))
    timings["transform"] = time.perf_counter() - t

    t = time.perf_counter()
    assoc = associate_instances(cat["positions"], cat["class"], cat["view"], cat["instance"], accepted, cfg)
    timings["association"] = time.perf_counter() - t

    t = time.perf_counter()
    rank = np.zeros(max(len(frames), 1), np.int64)
    rank[np.array(accepted, np.int64)] = np.arange(len(accepted))
    keep = select_by_score(cat["positions"], cat["score"], cfg.voxel_size_m, rank[cat["view"]])
    sel = {name: arr[keep] for name, arr in cat.items()}
    timings["merging"] = time.perf_counter() - t

    t = time.perf_counter()
    gid = assoc.lookup(sel["view"], sel["instance"])
    n_glob = len(assoc.members)
    if cfg.clustering.min_instance_views > 1 and n_glob:
        # Global instances seen in too few views are dropped: their points stay unassigned (not re-clustered).
        nviews = np.array([len({v for v, _ in assoc.members[g]}) for g in range(n_glob)])
        weak = np.flatnonzero(nviews < cfg.clustering.min_instance_views)
        gid[np.isin(gid, weak)] = _DROPPED
    gid, made, _ = cluster_unassigned(sel["positions"].astype(np.float64), sel["class"], gid, n_glob, cfg)
    gid[gid == _DROPPED] = UNASSIGNED
    unassigned = int(np.count_nonzero(gid == UNASSIGNED))
    clustered = set(range(n_glob, n_glob + made))
    timings["clustering"] = time.perf_counter() - t

    cloud = VineCloud(sel["positions"].astype(np.float64), sel["class"].astype(np.uint8), sel["score"].astype(np.float32),
                      gid.astype(np.int32), sel["view"].astype(np.int32), sel["pixel"].astype(np.int32))
    cloud, instances = _instances(cloud, assoc.class_of, assoc.members, clustered)
    timings["total"] = time.perf_counter() - t_all + sum(scan.timings.values())
    seen = [transform_points(report.correction(k), np.asarray(cast(RegistrationCloud, scan.registration_clouds[k]).fine.points))
            for k in accepted if scan.registration_clouds[k] is not None]
    return FusionResult(cloud, instances, report, [v.stats for v in scan.views], timings, assoc.merges, unassigned,
                        warnings, scene_points=np.vstack(seen) if seen else np.zeros((0, 3)))


def fuse_views(frames: Sequence[RGBDFrame], instances_per_frame: Sequence[Sequence[Instance]],
               config: FusionConfig | None = None) -> FusionResult:
    """Fuse the segmented views of a scan into one instance-labelled cloud (see the module docstring).

    ``frames[k]`` and ``instances_per_frame[k]`` are view k, in scan order (the registration chain follows it).
    ``result.timings['total']`` is the wall time of the whole fusion (s).
    """
    cfg = config or FusionConfig()
    return fuse_prepared(prepare_scan(frames, instances_per_frame, cfg), cfg)
