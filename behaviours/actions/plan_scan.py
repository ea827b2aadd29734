from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from planning.tasks import MotionPlanner


class PlanScan(MissionBehaviour):
    """Plan the scan of the current region (aim at its target, square pattern scaled by SCAN_SCALE).

    SUCCESS with PLAN and CAPTURE_TIMES; FAILURE ``plan_failed``. RUNNING while the job runs.
    Reads REGION, SCAN_SCALE, ENGAGED; writes PLAN, CAPTURE_TIMES.
    """

    reads = (keys.REGION, keys.SCAN_SCALE, keys.ENGAGED)
    writes = (keys.PLAN, keys.CAPTURE_TIMES)

    def __init__(self, name: str = "PlanScan") -> None:
        super().__init__(name)
        self._job = None

    def initialise(self) -> None:
        sv = self.services
        region = self.bb.get(keys.REGION)
        scale = float(self.bb.get(keys.SCAN_SCALE) or 1.0)
        q = self.hardware.arm.joint_state().q
        t = sv.planning.tasks

        def job():
            planner = MotionPlanner(sv.robot, sv.scene.world(), sv.planning)
            return planner.plan_to_scan(q, region.target, yaw_deg=t.scan_yaw_deg * scale,
                                        pitch_deg=t.scan_pitch_deg * scale)

        self._job = sv.jobs.submit(job)

    def update(self) -> Status:
        if not self._job.done():
            return Status.RUNNING
        res = self._job.result()
        if not res.ok:
            return self.fail(keys.PLAN_FAILED, f"scan: {res.reason.value}: {res.message}")
        res.info["engaged_after"] = None
        self.bb.set(keys.PLAN, res)
        self.emit_plan(res, "scan")
        self.bb.set(keys.CAPTURE_TIMES, list(res.info["capture_times"]))
        return self.ok(f"scan {res.trajectory.duration:.2f} s, {len(res.info['capture_times'])} views")
