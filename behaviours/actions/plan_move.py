from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from planning.tasks import MotionPlanner


class PlanMove(MissionBehaviour):
    """Plan back to a named configuration (``detect``, ``fold``) or to a detect pose with a joint_1
    offset; when the shears are engaged on a cut, retreat along the tool axis first (plan_back).

    SUCCESS with the plan in PLAN; FAILURE ``plan_failed``. RUNNING while the planning job runs.
    Reads ENGAGED; writes PLAN.
    """

    reads = (keys.ENGAGED,)
    writes = (keys.PLAN,)

    def __init__(self, name: str, target: str = "detect", joint_1_offset: float = 0.0) -> None:
        super().__init__(name)
        self.target = target
        self.joint_1_offset = joint_1_offset
        self._job = None

    def _plan(self, q: np.ndarray, engaged: np.ndarray | None):
        sv = self.services
        planner = MotionPlanner(sv.robot, sv.scene.world(), sv.planning)
        if self.joint_1_offset:
            goal = sv.robot.named(self.target).copy()
            goal[0] += self.joint_1_offset
            res = planner.plan_back(q, goal=goal, cut_point=engaged)
        else:
            res = planner.plan_back(q, self.target, cut_point=engaged)
        if res.ok:
            res.info["engaged_after"] = None
        return res

    def initialise(self) -> None:
        q = self.hardware.arm.joint_state().q
        engaged = self.bb.get(keys.ENGAGED)
        self._job = self.services.jobs.submit(lambda: self._plan(q, engaged))

    def update(self) -> Status:
        if not self._job.done():
            return Status.RUNNING
        try:
            res = self._job.result()
        except ValueError as e:
            return self.fail(keys.PLAN_FAILED, str(e))
        if not res.ok:
            return self.fail(keys.PLAN_FAILED, f"to {self.target}: {res.reason.value}: {res.message}")
        self.bb.set(keys.PLAN, res)
        self.emit_plan(res, "move")
        return self.ok(f"to {self.target} ({res.planner}, {res.trajectory.duration:.2f} s)")
