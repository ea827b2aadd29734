"""The hardware interfaces the mission tree drives.

Every call that moves something is non-blocking: it returns a handle at once, and the caller polls
``status()`` on each tick. The kinematic fake (``sim_hw``) and the ROS 2 adapters (``hardware.ros2``)
implement these with the same shape, so the tree does not know which one it drives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from perception.types import RGBDFrame
from planning.types import JointTrajectory


class HardwareError(RuntimeError):
    """A hardware call could not be carried out (the message says why)."""


class CameraError(HardwareError):
    """No frame could be captured (dropped, timed out, or a bad image)."""


class MotionStatus(StrEnum):
    RUNNING = "running"
    STOPPING = "stopping"  # cancelled or aborted, decelerating to rest
    SUCCEEDED = "succeeded"
    ABORTED = "aborted"  # stopped by the controller, a fault or the e-stop
    CANCELLED = "cancelled"  # stopped on request, now at rest

    @property
    def done(self) -> bool:
        return self in (MotionStatus.SUCCEEDED, MotionStatus.ABORTED, MotionStatus.CANCELLED)


@dataclass(frozen=True)
class JointState:
    """Measured joint state: time (s, robot clock), positions (rad), velocities (rad/s)."""

    stamp: float
    q: np.ndarray
    qd: np.ndarray


@dataclass(frozen=True)
class ArmHealth:
    """E-stop and fault state of the arm. ``fault`` is None when healthy, else a reason."""

    estop: bool = False
    fault: str | None = None

    @property
    def ok(self) -> bool:
        return not self.estop and self.fault is None


class Motion(ABC):
    """Handle on one trajectory execution."""

    @abstractmethod
    def status(self) -> MotionStatus: ...

    @abstractmethod
    def cancel(self) -> None:
        """Ask for a smooth stop; status goes STOPPING, then CANCELLED at rest."""

    @property
    @abstractmethod
    def error(self) -> str | None:
        """Why the motion was aborted, or None."""

    @abstractmethod
    def progress(self) -> float:
        """Fraction of the trajectory duration executed, in [0, 1]."""


class Arm(ABC):
    @abstractmethod
    def joint_state(self) -> JointState: ...

    @abstractmethod
    def health(self) -> ArmHealth: ...

    @abstractmethod
    def execute(self, trajectory: JointTrajectory) -> Motion:
        """Start executing a trajectory and return at once.

        Raises ValueError for a malformed trajectory (and then commands nothing) and HardwareError when
        the arm cannot move (e-stop, fault, another motion running).
        """

    @abstractmethod
    def stop(self) -> None:
        """Stop smoothly from whatever the arm is doing."""


class ShearsState(StrEnum):
    OPEN = "open"
    CLOSING = "closing"
    CLOSED = "closed"
    OPENING = "opening"
    FAULT = "fault"


class ShearsAction(ABC):
    """Handle on one close or open command."""

    @abstractmethod
    def status(self) -> MotionStatus: ...

    @property
    @abstractmethod
    def error(self) -> str | None: ...


class Shears(ABC):
    @abstractmethod
    def close(self) -> ShearsAction:
        """Start closing the blades (non-blocking)."""

    @abstractmethod
    def open(self) -> ShearsAction:
        """Start opening the blades (non-blocking); also clears a jam when it can. Asked while an opening is under
        way, it returns that opening's handle: a second open never restarts the blades' travel."""

    @abstractmethod
    def state(self) -> ShearsState: ...

    @abstractmethod
    def fault(self) -> str | None:
        """None when healthy, else why (e.g. ``jammed``, ``timeout``)."""


class Camera(ABC):
    @abstractmethod
    def capture(self) -> RGBDFrame:
        """The latest colour + aligned depth frame with its pose; raises CameraError if none."""


class Clock(ABC):
    @abstractmethod
    def now(self) -> float:
        """Robot time in seconds (simulated time in the fake, ROS time on the robot)."""


@dataclass
class Hardware:
    """What ``tree.setup(hardware=...)`` receives."""

    arm: Arm
    shears: Shears
    camera: Camera
    clock: Clock
    extras: dict = field(default_factory=dict)
