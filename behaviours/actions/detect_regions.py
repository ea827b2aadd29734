from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from behaviours.record import RegionEnd, RegionRecord
from perception.regions import RegionTarget, merge_region_candidates, region_candidates


class DetectRegions(MissionBehaviour):
    """Turn the detect frames into pruning-region targets (spur and arm instances, and canes from the
    cordon), merged across frames, nearest first; regions beyond reach are recorded as unreachable.

    SUCCESS always once the frames are processed (a vine with no regions is a valid, empty mission).
    Reads DETECT_FRAMES; writes REGIONS and the mission record. An unreachable region's work ends here
    (``services.region_ends`` is told, without frames).
    """

    reads = (keys.DETECT_FRAMES,)
    writes = (keys.REGIONS, keys.RECORD)

    def update(self) -> Status:
        frames = self.bb.get(keys.DETECT_FRAMES) or []
        cands = []
        for i, (frame, instances) in enumerate(frames):
            cands.extend(region_candidates(frame, instances, i))
        cfg = self.services.mission
        regions = merge_region_candidates(cands, cfg.region_merge_m)
        reach: list[RegionTarget] = []
        far: list[RegionTarget] = []
        for r in regions:
            (reach if np.linalg.norm(r.origin) <= cfg.max_region_distance_m else far).append(r)
        rec = self.record
        rec.detections = len(regions)
        for r in regions:
            rr = RegionRecord(r.id, r.class_name, r.origin)
            if r in far:
                rr.status, rr.reason = "unreachable", f"{np.linalg.norm(r.origin):.2f} m from the base"
            rec.regions.append(rr)
            if r in far:
                self.services.region_ends.notify(RegionEnd(rr))
        self.bb.set(keys.REGIONS, reach)
        self.event("regions", detected=len(regions), reachable=len(reach), regions=[r.to_json() for r in regions])
        return self.ok(f"{len(reach)} regions in reach, {len(far)} out of reach")
