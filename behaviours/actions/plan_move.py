from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour


class PlanMove(JobBehaviour):
    """Plan back to a named configuration (``detect``, ``fold``) or to a detect pose with a joint_1 offset
    (turned along the row) and a joint_6 offset (the camera tilted up); when the shears are engaged on a cut,
    retreat along the tool axis first (plan_back).

    SUCCESS with the plan in PLAN; FAILURE ``plan_failed:<the planner's reason>``. RUNNING while the planning job runs.
    Reads ENGAGED; writes PLAN.
    """

    reads = (keys.ENGAGED,)
    writes = (keys.PLAN,)

    def __init__(self, name: str, target: str = "detect", joint_1_offset: float = 0.0, joint_6_offset: float = 0.0) -> None:
        super().__init__(name)
        self.target = target
        self.joint_1_offset = joint_1_offset
        self.joint_6_offset = joint_6_offset

    def start(self):
        q = self.hardware.arm.joint_state().q
        engaged = self.bb.get(keys.ENGAGED)
        goal = None
        if self.joint_1_offset or self.joint_6_offset:
            goal = self.services.robot.named(self.target).copy()
            goal[0] += self.joint_1_offset
            goal[5] += self.joint_6_offset
        return lambda: self.planner().plan_back(q, self.target, cut_point=engaged, goal=goal)

    def finish(self, res) -> Status:
        if not res.ok:
            return self.fail(keys.with_kind(keys.PLAN_FAILED, res.reason), f"to {self.target}: {res.reason.value}: {res.message}")
        return self.accept_plan(res, "move", None, f"to {self.target} ({res.planner}, {res.trajectory.duration:.2f} s)")
