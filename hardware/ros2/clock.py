"""Robot time from ROS time: seconds since the adapters started, so mission timeouts and stamps stay small."""

from __future__ import annotations

from hardware.interfaces import Clock


class RosClock(Clock):
    """``now()``: ROS time of the node's clock (system time, or /clock with ``use_sim_time``) minus the epoch
    taken at construction. Message stamps convert with ``from_ros`` / ``to_ros``."""

    def __init__(self, node, epoch_s: float | None = None) -> None:
        self._clock = node.get_clock()
        self.epoch_s = self.ros_now() if epoch_s is None else float(epoch_s)
        self._listeners: list = []

    def on_rebase(self, fn) -> None:
        """``fn(delta)`` is called when ``rebase`` moves the epoch by ``delta`` s (to shift stored stamps)."""
        self._listeners.append(fn)

    def rebase(self) -> float:
        """Start robot time again at 0 now (a mission starts at robot time 0); returns the shift (s)."""
        new = self.ros_now()
        delta = new - self.epoch_s
        self.epoch_s = new
        for fn in self._listeners:
            fn(delta)
        return delta

    def ros_now(self) -> float:
        return self._clock.now().nanoseconds * 1e-9

    def now(self) -> float:
        return self.ros_now() - self.epoch_s

    def from_ros(self, stamp_s: float) -> float:
        return stamp_s - self.epoch_s

    def to_ros(self, t: float) -> float:
        return t + self.epoch_s


class LockstepClock(Clock):
    """Robot time of a simulated robot stepped on request (``LockstepDriver``): it moves only when a step is
    answered. Stamps are simulated time, so ``from_ros`` / ``to_ros`` are the identity."""

    lockstep = True

    def __init__(self) -> None:
        self.t = 0.0
        self.epoch_s = 0.0

    def now(self) -> float:
        return self.t

    def ros_now(self) -> float:
        return self.t

    def from_ros(self, stamp_s: float) -> float:
        return stamp_s

    def to_ros(self, t: float) -> float:
        return t

    def on_rebase(self, fn) -> None:
        pass

    def rebase(self) -> float:
        return 0.0
