"""The robot over ROS 2: the arm, shears, camera and clock adapters on one context, as a ``Hardware`` bundle."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hardware.interfaces import Hardware
from hardware.ros2.arm import RosArm
from hardware.ros2.camera import RosCamera
from hardware.ros2.clock import LockstepClock, RosClock
from hardware.ros2.config import Ros2Config
from hardware.ros2.runtime import RosRuntime
from hardware.ros2.shears import RosShears
from planning.robot_model import RobotModel

if TYPE_CHECKING:
    from hardware.ros2.kortex import KortexArm

log = logging.getLogger(__name__)


@dataclass
class RosRobot:
    runtime: RosRuntime
    clock: RosClock | LockstepClock
    arm: RosArm | KortexArm  # KortexArm for backend kortex_api
    shears: RosShears
    camera: RosCamera
    owns_runtime: bool = True

    @property
    def hardware(self) -> Hardware:
        return Hardware(self.arm, self.shears, self.camera, self.clock, extras={"ros": self})

    def wait_ready(self, timeout_s: float = 15.0) -> None:
        """Block until joint states, the controller, the shears service and a camera frame are there."""
        self.arm.wait_ready(timeout_s)
        self.shears.wait_ready(timeout_s)
        self.camera.wait_ready(timeout_s)

    def stats(self) -> dict:
        return {
            "joint_states": getattr(self.arm, "joint_state_count", None),
            "joint_states_dropped": self.arm.drops.as_dict() if hasattr(self.arm, "drops") else {},
            "frames_received": self.camera.received,
            "frames_captured": self.camera.captured,
            "frames_dropped": self.camera.frames_dropped,
            "frames_dropped_by_reason": self.camera.drops.as_dict(),
            "capture_wait_s": round(self.camera.wait_s, 2),
        }

    def close(self) -> None:
        close = getattr(self.arm, "close", None)
        if callable(close):
            close()
        if self.owns_runtime:
            self.runtime.close()


def connect(cfg: Ros2Config | None = None, robot: RobotModel | None = None, runtime: RosRuntime | None = None,
            name: str = "vineprune_hw", lockstep: bool = False, ros_args: list[str] | None = None) -> RosRobot:
    """Create the adapters (nothing waits here; call ``wait_ready``). ``robot``: the model whose hand-eye and
    limits the camera pose and the stops use. ``lockstep``: robot time is a simulator's, moved by a
    ``LockstepDriver`` (see ``hardware.ros2.lockstep``). ``ros_args``: the command line's ``--ros-args ...``."""
    cfg = cfg or Ros2Config()
    robot = robot or RobotModel()
    owns = runtime is None
    runtime = runtime or RosRuntime(cfg.network, name=name, ros_args=ros_args)
    clock = LockstepClock() if lockstep else RosClock(runtime.node)
    arm: RosArm | KortexArm
    if cfg.arm.backend == "kortex_api":
        from hardware.ros2.kortex import KortexArm

        arm = KortexArm(cfg.kortex, cfg.arm, robot, clock)
    else:
        arm = RosArm(runtime, cfg.arm, robot, clock)
    shears = RosShears(runtime, cfg.shears, clock)
    camera = RosCamera(runtime, cfg.camera, RobotModel(robot.config), arm, clock)
    clock.on_rebase(camera.rebase)
    return RosRobot(runtime, clock, arm, shears, camera, owns)
