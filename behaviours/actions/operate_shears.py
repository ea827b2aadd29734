from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from hardware.interfaces import HardwareError, MotionStatus, ShearsAction, ShearsState


class OperateShears(MissionBehaviour):
    """Close or open the shears and wait for the blades.

    SUCCESS when the blades finished; FAILURE ``shears_jammed`` when a close jammed, ``shears_fault``
    otherwise. Opening already-open shears succeeds at once. RUNNING while the blades move.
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


class CloseShears(OperateShears):
    """Close the blades on the cut (see OperateShears)."""

    def __init__(self, name: str = "CloseShears") -> None:
        super().__init__(name, close=True)


class OpenShears(OperateShears):
    """Open the blades (see OperateShears); also clears a jam."""

    def __init__(self, name: str = "OpenShears") -> None:
        super().__init__(name, close=False)
