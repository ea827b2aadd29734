from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour


class PlanCut(JobBehaviour):
    """Plan to the current cut from where the arm is: ``plan_to_cut`` when the shears are free,
    ``plan_to_cut_sequential`` (disengage, re-aim, re-engage) when they are on a previous cut and the
    mission goes cut to cut. CUT_ATTEMPT picks the recovery level: 0 best pose, 1 the next ranked pose,
    2 sampling transits. When no pose at the pruning point is collision-free the planner slides the cut along
    its organ inside the cut's window (``Cut.window``); where the plan puts the blades goes to the cut's
    ``closes_at``, the offset used to its record (``CutRecord.slid_m``).

    SUCCESS with PLAN; FAILURE ``plan_failed:<the planner's reason>`` (``ik``, ``collision``, ...). RUNNING while the job runs.
    Reads CUT, CUT_ATTEMPT, ENGAGED; writes PLAN.
    """

    reads = (keys.CUT, keys.CUT_ATTEMPT, keys.ENGAGED, keys.REGION)
    writes = (keys.PLAN, keys.RECORD)  # the cut's record: its planner, why it failed

    def start(self):
        cut = self.bb.get(keys.CUT).cut
        attempt = int(self.bb.get(keys.CUT_ATTEMPT) or 0)
        engaged = self.bb.get(keys.ENGAGED)
        q = self.hardware.arm.joint_state().q
        skip, sampling = (1, False) if attempt == 1 else (0, attempt >= 2)
        sequential = engaged is not None and self.services.mission.sequential_cuts

        def job():
            planner = self.planner()
            if sequential:
                return planner.plan_to_cut_sequential(q, engaged, cut, skip_poses=skip, sampling=sampling)
            return planner.plan_to_cut(q, cut, allowed_extra=None if engaged is None else [engaged],
                                       skip_poses=skip, sampling=sampling)

        return job

    def finish(self, res) -> Status:
        record = self.bb.get(keys.CUT)
        if not res.ok:
            record.reason = f"{res.reason.value}: {res.message}"
            return self.fail(keys.with_kind(keys.PLAN_FAILED, res.reason), f"cut {record.designation}: {record.reason}")
        record.planner = res.planner
        record.cut.closes_at = np.asarray(res.info["cut_point"], float)
        record.slid_m = float(res.info.get("cut_slide_m", 0.0))
        engaged = res.info.get("engaged_points", res.info.get("cut_point", record.cut.point))
        return self.accept_plan(res, "cut", engaged,
                                f"cut {record.designation}: {res.planner}, {res.trajectory.duration:.2f} s")
