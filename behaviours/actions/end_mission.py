from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class EndMission(MissionBehaviour):
    """Write the mission's outcome in the record. ``completed`` returns SUCCESS; ``aborted`` returns FAILURE
    (the safe-stop branch ends the mission this way), with the hardware's reason or the last step that failed.
    Reads LAST_FAILURE; writes RECORD."""

    reads = (keys.LAST_FAILURE,)
    writes = (keys.RECORD,)

    def __init__(self, name: str, outcome: str) -> None:
        super().__init__(name)
        self.outcome = outcome

    def update(self) -> Status:
        rec = self.record
        rec.outcome = self.outcome
        failure = self.bb.get(keys.LAST_FAILURE)
        if failure is not None:
            rec.last_failure = f"{failure['step']}: {failure['code']}: {failure['message']}"
        if self.outcome == "aborted":
            h = self.hardware.arm.health()
            if h.estop or h.fault:
                rec.reason = "e-stop" if h.estop else f"arm fault: {h.fault}"
            else:
                # the safe-stop steps before this one clear the error code: the record keeps the last failure
                rec.reason = f"a mission step failed ({rec.last_failure or 'unknown error'})"
            self.event("mission_aborted", reason=rec.reason)
            self.feedback_message = rec.reason
            return Status.FAILURE
        return Status.SUCCESS
