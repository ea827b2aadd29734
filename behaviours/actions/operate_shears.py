from __future__ import annotations

import logging

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from hardware.interfaces import HardwareError, MotionStatus, ShearsAction, ShearsState

log = logging.getLogger(__name__)


class OperateShears(MissionBehaviour):
    """Close or open the shears and wait for the blades.

    SUCCESS when the blades finished; FAILURE ``shears_jammed`` when a close jammed, ``shears_fault``
    otherwise. Opening already-open shears succeeds at once. RUNNING while the blades move.
    Preempted while closing (RUNNING -> INVALID: a stop, a guard above it), it opens the blades: nothing that
    interrupts a cut leaves them closing on the vine (the safe stop's own open then waits on that opening).
    """

    reads = (keys.CUT, keys.REGION)

    def __init__(self, name: str, close: bool) -> None:
        super().__init__(name)
        self.close = close
        self.action: ShearsAction | None = None
        self._error: str | None = None

    def initialise(self) -> None:
        self.action, self._error = None, None
        try:
            shears = self.hardware.shears
            if not self.close and shears.state() == ShearsState.OPEN:
                return
            self.action = shears.close() if self.close else shears.open()
        except HardwareError as e:
            self._error = str(e)

    def update(self) -> Status:
        if self._error is not None:
            return self.fail(keys.SHEARS_FAULT, self._error)
        if self.action is None:
            return self.ok("open")
        st = self.action.status()
        if not st.done:
            return Status.RUNNING
        if st == MotionStatus.SUCCEEDED:
            return self.ok("closed" if self.close else "opened")
        err = self.action.error or "failed"
        return self.fail(keys.SHEARS_JAMMED if "jam" in err else keys.SHEARS_FAULT, err)

    def terminate(self, new_status: Status) -> None:
        action, self.action = self.action, None
        if new_status != Status.INVALID or not self.close or action is None or action.status().done:
            return
        try:
            self.hardware.shears.open()
        except HardwareError as e:  # the safe stop opens them again and reports it
            log.warning("%s: could not open the shears it was closing: %s", self.name, e)


class CloseShears(OperateShears):
    """Close the blades on the cut (see OperateShears)."""

    def __init__(self, name: str = "CloseShears") -> None:
        super().__init__(name, close=True)


class OpenShears(OperateShears):
    """Open the blades (see OperateShears); also clears a jam."""

    def __init__(self, name: str = "OpenShears") -> None:
        super().__init__(name, close=False)
