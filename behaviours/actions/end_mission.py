from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class EndMission(MissionBehaviour):
    """Write the mission's outcome in the record.

    ``completed`` (the end of the pruning): SUCCESS, with outcome ``completed`` when every region was processed and
    every cut made, else ``completed_with_misses`` and the reason naming how many regions and cuts were missed and why
    (``MissionRecord.shortfall``; no region found is a miss too). ``stopped`` (the end of the safe stop): FAILURE, with
    the outcome and reason in STOP (``LatchStop`` set it). Reads STOP, LAST_FAILURE; writes RECORD."""

    reads = (keys.STOP, keys.LAST_FAILURE)
    writes = (keys.RECORD,)

    def __init__(self, name: str, outcome: str) -> None:
        super().__init__(name)
        if outcome not in ("completed", "stopped"):
            raise ValueError(f"EndMission outcome: expected completed or stopped, got {outcome!r}")
        self.outcome = outcome

    def update(self) -> Status:
        rec = self.record
        failure = self.bb.get(keys.LAST_FAILURE)
        if failure is not None:
            rec.last_failure = f"{failure['step']}: {failure['code']}: {failure['message']}"
        if self.outcome == "stopped":
            stop = self.bb.get(keys.STOP) or {"outcome": "aborted", "reason": "stopped"}
            rec.outcome, rec.reason = stop["outcome"], stop["reason"]
            self.event("mission_aborted" if rec.outcome == "aborted" else "mission_stopped", reason=rec.reason)
            self.feedback_message = rec.reason
            return Status.FAILURE
        short = rec.shortfall()
        rec.outcome, rec.reason = ("completed", "") if short is None else ("completed_with_misses", short)
        return self.ok(rec.reason or "completed")
