from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class NextCutAttempt(MissionBehaviour):
    """Recovery for a cut that could not be planned: try the next cut pose, then sampling transits.

    SUCCESS when a further attempt is left (CUT_ATTEMPT incremented); FAILURE when
    ``mission.max_plan_attempts`` were used. Reads/writes CUT_ATTEMPT.
    """

    reads = (keys.CUT_ATTEMPT, keys.CUT, keys.REGION)
    writes = (keys.CUT_ATTEMPT, keys.RECORD)

    def update(self) -> Status:
        attempt = int(self.bb.get(keys.CUT_ATTEMPT) or 0) + 1
        if attempt >= self.services.mission.max_plan_attempts:
            return self.fail(keys.PLAN_FAILED, "no planning attempt left")
        self.bb.set(keys.CUT_ATTEMPT, attempt)
        name = "next_cut_pose" if attempt == 1 else "sampling_planner"
        self.record.note_recovery(self.current_region(), self.bb.get(keys.CUT), name)
        self.event("recovery", name=name)
        return self.ok(name)
