from __future__ import annotations

from py_trees.common import Status

from behaviours.base import MissionBehaviour


class WaitUntilArmReady(MissionBehaviour):
    """Before the safe stop backs out of the canopy: wait for the e-stop (or arm fault) to be cleared (on the fake a
    fault's ``clear=`` trigger, on the robot the driver's fault reset). SUCCESS when the arm accepts motion again
    (at once when it was never stopped); RUNNING while it is held, up to ``mission.estop_wait_s`` of robot time;
    FAILURE after that: the arm stays held where it stopped, with the shears open, and the mission ends so."""

    def initialise(self) -> None:
        self._since = self.now()
        self._held = not self.hardware.arm.health().ok
        if self._held:
            self.event("waiting_for_arm", limit_s=self.services.mission.estop_wait_s)

    def update(self) -> Status:
        h = self.hardware.arm.health()
        if h.ok:
            if self._held:
                self.event("arm_cleared", waited_s=round(self.now() - self._since, 3))
            return self.ok("arm ready")
        limit = self.services.mission.estop_wait_s
        if self.now() - self._since >= limit:
            what = "e-stop" if h.estop else f"arm fault ({h.fault})"
            self.feedback_message = f"{what} not cleared within {limit:.0f} s: the arm holds where it stopped"
            return Status.FAILURE
        self.feedback_message = "e-stop engaged: waiting for it to be cleared" if h.estop else f"arm fault: {h.fault}"
        return Status.RUNNING
