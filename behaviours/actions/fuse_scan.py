from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour
from perception.fusion import fuse_views
from planning.scene import DepthView
from planning.surface import scan_surface


class FuseScan(JobBehaviour):
    """Segment the scan frames and fuse them into one instance-labelled cloud; the cloud, with every other
    surface the accepted views saw, joins the planning scene (``planning.surface.scan_surface``: by default as the surface
    the accepted views' depth agrees on, ``planning.scan_surface``; with its ``method: points``, as measured but the
    points many accepted views looked straight past, ``mission.fused_free_views``) and replaces the detect depth near it
    inside the accepted views' images and where they looked through (``mission.fused_seen_views``). SUCCESS with FUSION;
    FAILURE ``too_few_views`` when registration accepted fewer than ``mission.min_fused_views`` views. RUNNING while the
    job runs.
    ``follow_up``: SCAN_FRAMES holds the first scan's frames and then a further scan's (a second look, a follow-up);
    only the new ones are segmented (the earlier ones' segmentation is SCAN_INSTANCES) and the region's record keeps
    the first fusion's figures, with the further one's beside them under ``record_as``. Reads SCAN_FRAMES,
    SCAN_INSTANCES; writes FUSION and SCAN_INSTANCES (the rules measure the canes' width on the masks).
    """

    reads = (keys.SCAN_FRAMES, keys.SCAN_INSTANCES, keys.REGION)
    writes = (keys.FUSION, keys.SCAN_INSTANCES, keys.RECORD)
    error_code = keys.TOO_FEW_VIEWS

    def __init__(self, name: str = "FuseScan", follow_up: bool = False, record_as: str = "follow_up") -> None:
        super().__init__(name)
        self.follow_up, self.record_as = follow_up, record_as

    def start(self):
        sv = self.services
        frames = list(self.bb.get(keys.SCAN_FRAMES) or [])
        known = list(self.bb.get(keys.SCAN_INSTANCES) or []) if self.follow_up else []
        known = known[:len(frames)]

        def job():
            new = [sv.segmenter.segment(f) for f in frames[len(known):]]
            for f, inst in zip(frames[len(known):], new, strict=True):
                self.emit_frame(f, inst, self.record_as if self.follow_up else "scan")
            instances = known + new
            return (fuse_views(frames, instances, sv.fusion) if frames else None), instances

        return job

    def finish(self, out) -> Status:
        res, instances = out
        accepted = 0 if res is None else len(res.registration.accepted)
        region = self.current_region()
        if res is not None and region is not None:
            figures = {"points": len(res.cloud), "instances": len(res.instances), "accepted_views": accepted,
                       "fuse_s": round(res.timings.get("total", 0.0), 3)}
            if self.follow_up:
                region.fusion = {**region.fusion, self.record_as: figures}
            else:
                region.fusion = figures
        if accepted < self.services.mission.min_fused_views:
            return self.fail(keys.TOO_FEW_VIEWS, f"{accepted} views accepted (< {self.services.mission.min_fused_views})")
        self.bb.set(keys.FUSION, res)
        self.bb.set(keys.SCAN_INSTANCES, instances)
        region_target = self.bb.get(keys.REGION).target
        # the labelled cloud and every other surface the scan saw (an organ the segmenter missed is still in the way)
        obstacles = np.vstack([res.cloud.points, res.scene_points])
        m = self.services.mission
        frames = list(self.bb.get(keys.SCAN_FRAMES) or [])
        views = []
        for v in res.registration.views:
            if v.accepted and v.view < len(frames) and v.T_base_camera is not None:
                k = frames[v.view].intrinsics
                views.append(DepthView(frames[v.view].depth_m, k.fx, k.fy, k.cx, k.cy, v.T_base_camera))
        depth_range = (self.services.fusion.view.min_depth_m, self.services.fusion.view.max_depth_m)
        surface_cfg = self.services.planning.scan_surface
        raw = len(obstacles)
        obstacles = scan_surface(obstacles, views, surface_cfg, depth_range, m.fused_free_views, m.fused_free_margin_m)
        dropped = raw - len(obstacles) if surface_cfg.method == "points" else 0
        self.services.scene.see(views, depth_range)
        self.services.scene.add_fused(obstacles, region_target, m.fused_replaces_m, m.fused_covers_m,
                                      views=views, depth_range_m=depth_range,
                                      seen_margin_m=m.fused_seen_margin_m, seen_views=m.fused_seen_views)
        media = None
        if self.services.log.wants_media:
            media = self.services.log.save_arrays(f"fused_{self.services.log.count + 1:06d}", points=res.cloud.points,
                                                  class_id=res.cloud.class_id, instance=res.cloud.instance)
        self.event("fused", points=len(res.cloud), instances=len(res.instances), accepted_views=accepted, media=media,
                   free_points_dropped=dropped, obstacle_points=len(obstacles))
        return self.ok(f"{len(res.cloud)} points, {len(res.instances)} instances")
