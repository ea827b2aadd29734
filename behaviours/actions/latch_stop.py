from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class LatchStop(MissionBehaviour):
    """The first step of the safe stop: make sure STOP says why the mission is stopping, and keep it set, so the
    mission never resumes on its own when the e-stop is cleared. STOP set already (the operator, a signal, the timeout,
    an internal error) is kept; else it becomes ``aborted`` with the e-stop, the arm fault, or the step that failed
    (LAST_FAILURE). Always SUCCESS. Reads LAST_FAILURE; writes STOP, RECORD."""

    reads = (keys.LAST_FAILURE,)
    writes = (keys.STOP, keys.RECORD)

    def update(self) -> Status:
        stop = self.bb.get(keys.STOP)
        failure = self.bb.get(keys.LAST_FAILURE)
        if failure is not None:
            self.record.last_failure = f"{failure['step']}: {failure['code']}: {failure['message']}"
        if stop is None:
            h = self.hardware.arm.health()
            if h.estop or h.fault:
                reason = "e-stop" if h.estop else f"arm fault: {h.fault}"
            else:
                reason = f"a mission step failed ({self.record.last_failure or 'unknown error'})"
            stop = {"outcome": "aborted", "reason": reason}
            self.bb.set(keys.STOP, stop)
        self.event("safe_stop", outcome=stop["outcome"], reason=stop["reason"])
        return self.ok(stop["reason"])
