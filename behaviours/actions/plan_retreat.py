from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from planning.tasks import MotionPlanner


class PlanRetreat(MissionBehaviour):
    """Plan a retreat of 5-15 cm along the tool axis (to clear a jam, or to leave the canopy on a fault).

    SUCCESS with PLAN; FAILURE ``plan_failed`` when no collision-free retreat exists. Reads ENGAGED.
    """

    reads = (keys.ENGAGED,)
    writes = (keys.PLAN,)

    def __init__(self, name: str = "PlanRetreat") -> None:
        super().__init__(name)
        self._job = None

    def initialise(self) -> None:
        sv = self.services
        q = self.hardware.arm.joint_state().q
        engaged = self.bb.get(keys.ENGAGED)
        self._job = sv.jobs.submit(
            lambda: MotionPlanner(sv.robot, sv.scene.world(), sv.planning).plan_retreat(q, engaged))

    def update(self) -> Status:
        if not self._job.done():
            return Status.RUNNING
        res = self._job.result()
        if not res.ok:
            return self.fail(keys.PLAN_FAILED, f"retreat: {res.reason.value}: {res.message}")
        res.info["engaged_after"] = None
        self.bb.set(keys.PLAN, res)
        self.emit_plan(res, "retreat")
        return self.ok("retreat planned")
