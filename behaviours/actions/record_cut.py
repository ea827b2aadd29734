from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from behaviours.record import RegionEnd


class RecordCut(MissionBehaviour):
    """Record the outcome of the current cut: ``executed`` (the shears closed fully on it; the part above the
    cut, and what the plant model says grew from it, leave the planning scene, but the perceived wood nearer to what
    the model says stays, and with CUT_VIEW (``LookAtCut``) only where that frame sees past it) or ``missed`` (after the
    recoveries gave up; the reason is the failure that ended them, ``code: message``). Always SUCCESS. Reads CUT, ERROR,
    LAST_FAILURE, CUT_VIEW; clears CUT_VIEW.
    """

    reads = (keys.CUT, keys.ERROR, keys.LAST_FAILURE, keys.REGION, keys.CUT_VIEW)
    writes = (keys.CUT_ATTEMPT, keys.RECORD, keys.CUT_VIEW)

    def __init__(self, name: str, status: str) -> None:
        super().__init__(name)
        self.result = status

    def update(self) -> Status:
        cut = self.bb.get(keys.CUT)
        cut.status = self.result
        if self.result == "executed":  # the part above the cut fell: the planning scene forgets it
            made = cut.cut
            at = made.closes_at if made.closes_at is not None else made.point  # where the blades closed
            view = self.bb.get(keys.CUT_VIEW)
            fusion = self.services.fusion.view
            self.services.scene.forget_cut(at, made.unit_axis(), made.removes, made.keeps,
                                           views=[view] if view is not None else (),
                                           depth_range_m=(fusion.min_depth_m, fusion.max_depth_m))
        self.bb.set(keys.CUT_VIEW, None)
        if self.result == "missed":  # why: the failure that ended its recoveries (a plan's with the planner's reason)
            failure = self.bb.get(keys.LAST_FAILURE)
            if failure is not None:
                code = failure["code"]
                planned = keys.matches(code, keys.PLAN_FAILED) and cut.reason
                detail = cut.reason if planned else failure["message"]
                kind = code.split(":", 1)[1] + ": " if ":" in code else ""
                cut.reason = f"{code}: {detail.removeprefix(kind) if kind else detail}"  # the kind is in the code
            elif not cut.reason:
                cut.reason = str(self.bb.get(keys.ERROR) or "failed")
        self.bb.set(keys.CUT_ATTEMPT, 0)
        self.event("cut", designation=cut.designation, status=self.result, reason=cut.reason, planner=cut.planner)
        return self.ok(f"{cut.designation} {self.result}")


class RecordRegion(MissionBehaviour):
    """Record the end of the current region: ``done`` (``missed`` when it had cuts and none was made) or ``skipped``
    (with the last error; the region's last failure when the steps that made the arm safe since cleared it), and tell
    ``services.region_ends`` (a ``RegionEnd`` with the region's scan frames and the centre of its scan pattern). Always
    SUCCESS. Empties SCAN_FRAMES and SCAN_INSTANCES: the region's scan is over, and a region left before its scan must
    not be given this one's frames."""

    reads = (keys.REGION, keys.ERROR, keys.LAST_FAILURE)
    writes = (keys.SCAN_SCALE, keys.RECORD, keys.SCAN_FRAMES, keys.SCAN_INSTANCES)

    def __init__(self, name: str, status: str) -> None:
        super().__init__(name)
        self.result = status

    def update(self) -> Status:
        rec = self.current_region()
        failure = self.bb.get(keys.LAST_FAILURE)
        if rec is not None and failure is not None and failure["region"] == rec.id:  # the last failure was in this region
            rec.last_failure = f"{failure['code']}: {failure['message']}"
        if rec is not None and rec.status in ("pending",):
            rec.status = self.result
            if self.result == "done" and rec.cuts and not any(c.status == "executed" for c in rec.cuts):
                rec.status = "missed"
                rec.reason = f"none of its {len(rec.cuts)} cuts was made"
            if self.result == "skipped":
                rec.reason = str(self.bb.get(keys.ERROR) or rec.last_failure or "failed")
        elif rec is not None and self.result == "skipped" and not rec.reason:
            rec.reason = str(self.bb.get(keys.ERROR) or rec.last_failure or "failed")
        self.bb.set(keys.SCAN_SCALE, 1.0)
        self.event("region_end", region=None if rec is None else rec.id, status=self.result if rec is None else rec.status)
        if rec is not None:
            frames = tuple(self.bb.get(keys.SCAN_FRAMES) or ())
            self.services.region_ends.notify(RegionEnd(rec, np.asarray(self.bb.get(keys.REGION).target, float), frames))
        self.bb.set(keys.SCAN_FRAMES, [])
        self.bb.set(keys.SCAN_INSTANCES, [])
        return self.ok(self.result if rec is None else rec.status)
