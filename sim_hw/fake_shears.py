"""The fake shears: a close takes the actuation time, then cuts whatever organ is between the blades."""

from __future__ import annotations

from hardware.interfaces import HardwareError, MotionStatus, Shears, ShearsAction, ShearsState
from sim_hw.clock import SimClock
from sim_hw.fake_arm import FakeArm
from sim_hw.faults import FaultPlan
from sim_hw.world import CutEvent, SimWorld


class FakeShearsAction(ShearsAction):
    def __init__(self, kind: str, t_end: float) -> None:
        self.kind = kind
        self.t_end = t_end
        self._status = MotionStatus.RUNNING
        self._error: str | None = None
        self.cut: CutEvent | None = None

    def status(self) -> MotionStatus:
        return self._status

    @property
    def error(self) -> str | None:
        return self._error


class FakeShears(Shears):
    """Shears on their own I/O: an e-stop stops a close where it is (fault ``estop``); ``open()`` still
    works, so the blades never have to stay closed on the vine."""

    def __init__(self, world: SimWorld, arm: FakeArm, clock: SimClock, faults: FaultPlan | None = None,
                 actuation_s: float = 0.4) -> None:
        self.world = world
        self.arm = arm
        self.clock = clock
        self.faults = faults or FaultPlan()
        self.actuation_s = actuation_s
        self._state = ShearsState.OPEN
        self._fault: str | None = None
        self._action: FakeShearsAction | None = None
        self._jam = False
        self._driver_fault = False
        self.closes = 0
        clock.add_stepper(self._step)

    def state(self) -> ShearsState:
        return self._state

    def fault(self) -> str | None:
        return self._fault

    def close(self) -> ShearsAction:
        if self._state == ShearsState.FAULT:
            raise HardwareError(f"shears fault ({self._fault}): open them first")
        if self._state != ShearsState.OPEN:
            raise HardwareError(f"shears are {self._state.value}: can only close from open")
        now = self.clock.now()
        self._jam = self.faults.opportunity("shears_jam", now) is not None
        self._driver_fault = not self._jam and self.faults.opportunity("shears_fault", now) is not None
        self.faults.note_close()
        self.closes += 1
        self._state = ShearsState.CLOSING
        self._action = FakeShearsAction("close", now + self.actuation_s)
        return self._action

    def open(self) -> ShearsAction:
        now = self.clock.now()
        if self._state == ShearsState.OPEN:
            a = FakeShearsAction("open", now)
            a._status = MotionStatus.SUCCEEDED
            return a
        if self._action is not None and not self._action.status().done:
            if self._action.kind == "open":  # already opening: that opening goes on
                return self._action
            self._action._status = MotionStatus.CANCELLED
        self._state = ShearsState.OPENING
        self._action = FakeShearsAction("open", now + self.actuation_s)
        return self._action

    def _step(self, now: float) -> None:
        a = self._action
        if a is None or a.status().done:
            return
        if a.kind == "close" and self.arm.health().estop:  # the e-stop stops the blades where they are
            a._status = MotionStatus.ABORTED
            a._error = "estop"
            self._fault = "estop"
            self._state = ShearsState.FAULT
            return
        if now < a.t_end - 1e-9:
            return
        if a.kind == "open":
            self._state = ShearsState.OPEN
            self._fault = None
            a._status = MotionStatus.SUCCEEDED
            return
        if self._jam or self._driver_fault:  # the blades stop without cutting
            fault = "jammed" if self._jam else "overcurrent"
            self._jam = self._driver_fault = False
            self._state = ShearsState.FAULT
            self._fault = fault
            a._status = MotionStatus.ABORTED
            a._error = fault if fault == "jammed" else f"driver fault: {fault}"
            self.world.jam(self.arm.q, now)
            return
        ev = self.world.close_shears(self.arm.q, now)
        a.cut = ev
        if ev.outcome == "too_thick":
            self._state = ShearsState.FAULT
            self._fault = "too_thick"
            a._status = MotionStatus.ABORTED
            a._error = f"organ too thick to cut ({ev.diameter_mm:.1f} mm)"
            return
        self._state = ShearsState.CLOSED
        a._status = MotionStatus.SUCCEEDED
