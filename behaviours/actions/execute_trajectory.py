from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from hardware.interfaces import HardwareError, Motion, MotionStatus


class ExecuteTrajectory(MissionBehaviour):
    """Execute the trajectory of ``PLAN`` on the arm, polling the motion.

    RUNNING while the arm moves; SUCCESS when it reached the end (``ENGAGED`` becomes the plan's
    ``engaged_after`` when the motion starts into the canopy, or when it ends); FAILURE with
    ``exec_aborted`` when the controller aborted it, ``hardware_fault`` on e-stop or a refused command.
    Preempted, it cancels the motion (smooth stop).
    Reads PLAN; writes ENGAGED, ERROR.
    """

    reads = (keys.PLAN,)
    writes = (keys.ENGAGED,)

    def __init__(self, name: str = "ExecuteTrajectory") -> None:
        super().__init__(name)
        self.motion: Motion | None = None
        self._error: str | None = None

    def initialise(self) -> None:
        self.motion, self._error = None, None
        plan = self.bb.get(keys.PLAN)
        if plan is None or plan.trajectory is None:
            self._error = "no trajectory to execute"
            return
        try:
            self.motion = self.hardware.arm.execute(plan.trajectory)
            self.event("motion_start", duration_s=round(plan.trajectory.duration, 3), planner=plan.planner)
            if plan.info.get("engaged_after") is not None:  # heading into the canopy: a safe stop must back out
                self.bb.set(keys.ENGAGED, plan.info["engaged_after"])
        except (ValueError, HardwareError) as e:
            self._error = str(e)

    def update(self) -> Status:
        if self.motion is None:
            code = keys.HARDWARE_FAULT if "stop" in (self._error or "") else keys.PLAN_FAILED
            return self.fail(code, self._error or "no motion")
        st = self.motion.status()
        if st in (MotionStatus.RUNNING, MotionStatus.STOPPING):
            self.feedback_message = f"moving {self.motion.progress():.0%}"
            return Status.RUNNING
        self.event("motion_end", status=st.value, error=self.motion.error)
        if st == MotionStatus.SUCCEEDED:
            plan = self.bb.get(keys.PLAN)
            self.bb.set(keys.ENGAGED, plan.info.get("engaged_after"))
            return self.ok("arrived")
        if self.motion.error == "estop":
            return self.fail(keys.HARDWARE_FAULT, "e-stop during the motion")
        return self.fail(keys.EXEC_ABORTED, f"motion {st.value}: {self.motion.error}")

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.motion is not None and not self.motion.status().done:
            self.motion.cancel()
