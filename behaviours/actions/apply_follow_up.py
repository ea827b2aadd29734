from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour
from behaviours.record import CutRecord
from perception.rules_stage import RulesOutcome


class ApplyFollowUp(JobBehaviour):
    """Place the region's cuts again from the fusion of its first scan and of the follow-up scan
    (``rules.follow_up_of``, a ``RulesOutcome``: the kept cane extended beyond where the first scan saw it end, with the nodes the
    follow-up saw there; the decision stays the first scan's). The new cuts replace CUTS and the record's.

    SUCCESS with the new cuts; FAILURE ``no_valid_cut`` when the rules stage cannot read the cloud (the tree
    then keeps the first plan's cuts). RUNNING while the job runs. Reads FUSION, REGION; writes CUTS, CUT_ATTEMPT,
    FOLLOW_UP (cleared: one follow-up per region).
    """

    reads = (keys.FUSION, keys.REGION)
    writes = (keys.CUTS, keys.CUT_ATTEMPT, keys.FOLLOW_UP, keys.RECORD)
    error_code = keys.NO_VALID_CUT

    def start(self):
        fusion, region = self.bb.get(keys.FUSION), self.bb.get(keys.REGION)
        self.bb.set(keys.FOLLOW_UP, None)
        return lambda: self.services.rules.follow_up_of(fusion, region)

    def finish(self, result: RulesOutcome) -> Status:
        decision, cuts, what = result.decision, [CutRecord(c) for c in result.cuts], result.note
        rec = self.current_region()
        if rec is not None:
            rec.decision, rec.cuts, rec.follow_up = decision, list(cuts), what or "follow-up scan made"
        self.bb.set(keys.CUTS, list(cuts))
        self.bb.set(keys.CUT_ATTEMPT, 0)
        self.event("follow_up", decision=decision, what=what, cuts=[c.to_json() for c in cuts])
        return self.ok(f"{decision}: {len(cuts)} cuts after the follow-up scan")
