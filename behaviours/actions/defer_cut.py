from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class DeferCut(MissionBehaviour):
    """Recovery for a cut no plan reaches: when the region still has cuts to come, put it at the end of CUTS,
    to be tried once more after them. A later cut (the second cut on the parent) may remove the
    neighbouring canes that block every pose of this one, and it leaves the planning scene with them; the plant
    ends the same when both cuts are made.

    SUCCESS when the cut was deferred (status ``deferred``); FAILURE when it was deferred before, when no cut
    of the region is still to come, or when ``mission.defer_blocked_cuts`` is off.
    Reads CUT, CUTS; writes CUTS (appended), CUT_ATTEMPT.
    """

    reads = (keys.CUT, keys.CUTS, keys.REGION)
    writes = (keys.CUTS, keys.CUT_ATTEMPT, keys.RECORD)

    def update(self) -> Status:
        cut, cuts = self.bb.get(keys.CUT), self.bb.get(keys.CUTS)
        if not self.services.mission.defer_blocked_cuts or cut is None or cuts is None:
            return Status.FAILURE
        if cut.deferred:
            self.feedback_message = "deferred once already"
            return Status.FAILURE
        later = [c for c in cuts if c is not cut and c.status == "planned"]
        if not later:
            self.feedback_message = "no later cut in this region"
            return Status.FAILURE
        cut.deferred = True
        cut.status = "deferred"
        cuts.append(cut)
        self.bb.set(keys.CUTS, cuts)
        self.bb.set(keys.CUT_ATTEMPT, 0)
        self.record.note_recovery(self.current_region(), cut, "defer_blocked_cut")
        self.event("recovery", name="defer_blocked_cut", designation=cut.designation,
                   after=[c.designation for c in later])
        return self.ok(f"{cut.designation} after {', '.join(c.designation for c in later)}")
