from __future__ import annotations

from typing import Any

from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour
from hardware.interfaces import CameraError
from planning.scene import DepthView


class LookAtCut(JobBehaviour):
    """Capture one depth frame from where the shears just cut (the wrist camera looks at the cut): CUT_VIEW, with
    which ``RecordCut`` lets the wood the cut removed leave the planning scene only where this frame sees past it
    (``PerceivedScene.forget_cut``): the plant model says what fell, the camera confirms it, and wood the model took
    for part of the removed organ but still standing (a spur growing from just below the cut) stays in the way.

    SUCCESS with CUT_VIEW set; FAILURE ``camera_failed`` when the camera gives no frame (CUT_VIEW stays None: the tree
    goes on, and the scene forgets by the model alone). RUNNING while the capture runs. Writes CUT_VIEW.
    """

    writes = (keys.CUT_VIEW,)
    error_code = keys.CAMERA_FAILED

    def initialise(self) -> None:
        self.bb.set(keys.CUT_VIEW, None)
        super().initialise()

    def start(self):
        camera = self.hardware.camera

        def job() -> Any:
            try:
                return camera.capture()
            except CameraError as e:
                return e

        return job

    def finish(self, frame) -> Status:
        if isinstance(frame, CameraError):
            return self.fail(keys.CAMERA_FAILED, str(frame))
        k = frame.intrinsics
        self.bb.set(keys.CUT_VIEW, DepthView(frame.depth_m, k.fx, k.fy, k.cx, k.cy, frame.T_base_camera))
        self.emit_frame(frame, None, "cut")
        return self.ok("the cut seen")
