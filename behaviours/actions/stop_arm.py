from __future__ import annotations

import numpy as np
from py_trees.common import Status

from behaviours.base import MissionBehaviour


class StopArm(MissionBehaviour):
    """Stop the arm smoothly and wait until it is at rest. RUNNING while it decelerates; SUCCESS at rest
    (also when e-stopped: the arm is then halted already)."""

    def initialise(self) -> None:
        self.hardware.arm.stop()

    def update(self) -> Status:
        if np.max(np.abs(self.hardware.arm.joint_state().qd)) > 1e-6 and not self.hardware.arm.health().estop:
            return Status.RUNNING
        return self.ok("at rest")
