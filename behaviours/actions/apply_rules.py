from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour
from behaviours.record import CutRecord, RegionRecord
from perception.regions import RegionTarget
from perception.rules_stage import RulesOutcome


class ApplyRules(JobBehaviour):
    """Build the plant model of the fused cloud and apply the agronomic rules: the region's decision and its
    ordered cuts (``Plant.Region.Order``) go to CUTS and the record.

    SUCCESS with the cuts (possibly none: a region with no valid cut is recorded and left as it is, and so is
    one the rules stage recognises as a region already planned, decision ``duplicate``);
    FAILURE ``no_valid_cut`` only when the rules stage itself fails on the cloud. RUNNING while the job runs.
    The rules stage (``services.rules``) returns a ``perception.rules_stage.RulesOutcome``; its cuts become the
    mission's records (``CutRecord``); a region tried again keeps in its record the cuts its earlier attempt made
    (they happened), the new plan's follow them. Regions of the scan's plant graph that no detection accounts for
    (``outcome.discovered``) are added to REGIONS: the region loop scans and prunes them after the others. The plant
    graph's arms, spurs and canes, all round (``outcome.volume_points``), join the planning scene's hidden layer
    (``PerceivedScene.add_hidden``): the scan saw their front halves.
    Reads FUSION, REGION, REGIONS, SCAN_FRAMES, SCAN_INSTANCES (the segmented views, for the vigour); writes
    CUTS, CUT_ATTEMPT, REGIONS (the regions found in the scan), FOLLOW_UP (where the plan asks a follow-up scan
    to look, ``outcome.follow_up``, when ``mission.follow_up_scans``; else None) and SECOND_LOOK (the pattern factor
    of the second look the plan asks for, ``outcome.second_look``, when ``mission.second_look_scans`` and the plan has
    cuts; else None).

    ``second_look``: the region planned again from the fusion of its first scan and of its second look (the
    decision may change); SECOND_LOOK is cleared (one per region) and FOLLOW_UP is the new plan's. A failure here
    leaves the first plan's CUTS and FOLLOW_UP as they were (the tree goes on with them).
    """

    reads = (keys.FUSION, keys.REGION, keys.REGIONS, keys.SCAN_FRAMES, keys.SCAN_INSTANCES)
    writes = (keys.CUTS, keys.CUT_ATTEMPT, keys.REGIONS, keys.FOLLOW_UP, keys.SECOND_LOOK, keys.RECORD)
    error_code = keys.NO_VALID_CUT

    def __init__(self, name: str = "ApplyRules", second_look: bool = False) -> None:
        super().__init__(name)
        self.second_look = second_look

    def initialise(self) -> None:
        self.bb.set(keys.SECOND_LOOK, None)  # a failed rules stage asks for no second look; a second look is once
        if not self.second_look:
            self.bb.set(keys.FOLLOW_UP, None)  # ... nor for a follow-up
        super().initialise()

    def start(self):
        fusion, region, regions = self.bb.get(keys.FUSION), self.bb.get(keys.REGION), self.bb.get(keys.REGIONS)
        frames, instances = self.bb.get(keys.SCAN_FRAMES), self.bb.get(keys.SCAN_INSTANCES)
        views = (list(frames), list(instances)) if frames and instances and len(frames) == len(instances) else None
        return lambda: self.services.rules(fusion, region, regions, views=views)

    def add_found_regions(self, found: list) -> None:
        """Regions the scan showed that the detection missed join the end of REGIONS (and the record), within
        reach and up to ``mission.max_found_regions`` per mission."""
        cfg = self.services.mission
        regions = self.bb.get(keys.REGIONS)
        rec = self.record
        added = sum(1 for r in rec.regions if r.found)
        for class_name, origin in found:
            if added >= cfg.max_found_regions or regions is None:
                return
            if np.linalg.norm(origin) > cfg.max_region_distance_m:
                continue
            rid = max((r.id for r in rec.regions), default=0) + 1
            target = RegionTarget(rid, class_name, np.asarray(origin, float), np.asarray(origin, float) + [0.0, 0.0, 0.05],
                                  1.0, [])
            regions.append(target)
            rec.regions.append(RegionRecord(rid, class_name, target.origin, found=True))
            added += 1
            self.event("region_found", region=target.to_json())
        self.bb.set(keys.REGIONS, regions)

    def finish(self, result: RulesOutcome) -> Status:
        decision, cuts = result.decision, [CutRecord(c) for c in result.cuts]
        rec = self.current_region()
        if rec is not None:
            if self.second_look:
                rec.second_look = (f"second look made: {rec.decision} with {len(rec.cuts)} cuts before, {decision} with "
                                   f"{len(cuts)} after")
            rec.decision = decision
            made = [c for c in rec.cuts if c.status == "executed"]  # a retried region keeps the cuts it made before
            rec.cuts = made + list(cuts)
            if decision == "duplicate" and not made:
                rec.status, rec.reason = "duplicate", "the fused region is one already planned (detected twice)"
            elif not rec.cuts:
                rec.status, rec.reason = "no_cut", "no valid cut"
        self.bb.set(keys.CUTS, list(cuts))
        self.bb.set(keys.CUT_ATTEMPT, 0)
        follow = result.follow_up if self.services.mission.follow_up_scans else None
        self.bb.set(keys.FOLLOW_UP, None if follow is None or not cuts else np.asarray(follow, float))
        look = result.second_look if self.services.mission.second_look_scans else None
        if not self.second_look and look is not None and cuts:
            self.bb.set(keys.SECOND_LOOK, float(look))
        self.add_found_regions(result.discovered)
        volume = result.volume_points
        if volume is not None and len(volume):  # the organs' unseen backs: the jaws reach round them
            self.services.scene.add_hidden(np.asarray(volume, float))
        self.event("decision", decision=decision, cuts=[c.to_json() for c in cuts], second_look=self.second_look)
        return self.ok(f"{decision}: {len(cuts)} cuts" + (" after the second look" if self.second_look else ""))
