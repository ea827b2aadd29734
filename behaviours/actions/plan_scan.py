from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour


class PlanScan(JobBehaviour):
    """Plan the scan of the current region (aim at its target, or at the point in ``target_key`` for a follow-up
    scan; square pattern scaled by SCAN_SCALE, and by the factor in ``scale_key`` for a second look); when the
    shears are still engaged on a cut (the region is retried after a failure there), the plan first retreats along
    the tool axis.

    SUCCESS with PLAN and CAPTURE_TIMES; FAILURE ``plan_failed:<the planner's reason>`` (``plan_failed`` when
    ``target_key`` holds no point or ``scale_key`` no factor). RUNNING while the job runs. Reads REGION, SCAN_SCALE,
    ENGAGED (and ``target_key``, ``scale_key``); writes PLAN, CAPTURE_TIMES.
    """

    reads: tuple[str, ...] = (keys.REGION, keys.SCAN_SCALE, keys.ENGAGED)
    writes = (keys.PLAN, keys.CAPTURE_TIMES)

    def __init__(self, name: str = "PlanScan", target_key: str | None = None, scale_key: str | None = None) -> None:
        self.target_key, self.scale_key = target_key, scale_key
        extra = tuple(k for k in (target_key, scale_key) if k is not None)
        if extra:  # registered by MissionBehaviour.__init__
            self.reads = (*type(self).reads, *extra)
        super().__init__(name)

    def start(self):
        target = self.bb.get(keys.REGION).target if self.target_key is None else self.bb.get(self.target_key)
        factor = 1.0 if self.scale_key is None else self.bb.get(self.scale_key)
        if target is None or factor is None:
            return lambda: None
        scale = float(self.bb.get(keys.SCAN_SCALE) or 1.0) * float(factor)
        q = self.hardware.arm.joint_state().q
        engaged = self.bb.get(keys.ENGAGED)
        t = self.services.planning.tasks
        return lambda: self.planner().plan_to_scan(q, target, yaw_deg=t.scan_yaw_deg * scale,
                                                   pitch_deg=t.scan_pitch_deg * scale, cut_point=engaged)

    def finish(self, res) -> Status:
        if res is None:
            return self.fail(keys.PLAN_FAILED, f"scan: no target in {self.target_key}" if self.scale_key is None
                             else f"scan: no target in {self.target_key} or no factor in {self.scale_key}")
        if not res.ok:
            return self.fail(keys.with_kind(keys.PLAN_FAILED, res.reason), f"scan: {res.reason.value}: {res.message}")
        self.bb.set(keys.CAPTURE_TIMES, list(res.info["capture_times"]))
        return self.accept_plan(res, "scan", None,
                                f"scan {res.trajectory.duration:.2f} s, {len(res.info['capture_times'])} views")
