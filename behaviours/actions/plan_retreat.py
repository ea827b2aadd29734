from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour


class PlanRetreat(JobBehaviour):
    """Plan a retreat of 5-15 cm along the tool axis (to clear a jam, or to leave the canopy on a fault).

    SUCCESS with PLAN; FAILURE ``plan_failed:<the planner's reason>`` when no collision-free retreat exists. Reads ENGAGED.
    """

    reads = (keys.ENGAGED,)
    writes = (keys.PLAN,)

    def start(self):
        q = self.hardware.arm.joint_state().q
        engaged = self.bb.get(keys.ENGAGED)
        return lambda: self.planner().plan_retreat(q, engaged)

    def finish(self, res) -> Status:
        if not res.ok:
            return self.fail(keys.with_kind(keys.PLAN_FAILED, res.reason), f"retreat: {res.reason.value}: {res.message}")
        return self.accept_plan(res, "retreat", None, "retreat planned")
