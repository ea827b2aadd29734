from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from hardware.interfaces import CameraError
from perception.regions import frame_points
from planning.scene import DepthView


class CaptureDetectFrame(MissionBehaviour):
    """Capture one frame at the current (detect) pose and segment it; appended to DETECT_FRAMES (unless
    ``for_regions`` is off: a view of the canopy above the cordon, taken only for the planning scene). Its depth
    joins the planning scene (the whole vine as the camera sees it), and what it saw through counts against the
    scene's row keep-out (``PerceivedScene.see``).

    SUCCESS with the frame stored; FAILURE ``camera_failed`` when no frame could be had after
    ``retries`` attempts (one a tick). Reads/writes DETECT_FRAMES.
    """

    reads = (keys.DETECT_FRAMES,)
    writes = (keys.DETECT_FRAMES,)

    def __init__(self, name: str = "CaptureDetectFrame", retries: int = 3, for_regions: bool = True) -> None:
        super().__init__(name)
        self.retries = retries
        self.for_regions = for_regions
        self._tries = 0

    def initialise(self) -> None:
        self._tries = 0

    def update(self) -> Status:
        self._tries += 1
        try:
            frame = self.hardware.camera.capture()
        except CameraError as e:
            if self._tries < self.retries:
                self.feedback_message = f"camera: {e}, retrying"
                return Status.RUNNING
            return self.fail(keys.CAMERA_FAILED, str(e))
        scene = self.services.scene
        scene.add_points(frame_points(frame), "detect")
        k = frame.intrinsics
        scene.see([DepthView(frame.depth_m, k.fx, k.fy, k.cx, k.cy, frame.T_base_camera)],
                  (self.services.fusion.view.min_depth_m, self.services.fusion.view.max_depth_m))
        if not self.for_regions:
            self.emit_frame(frame, None, "detect")
            self.event("detect_frame", instances=0, for_regions=False)
            return self.ok("depth for the planning scene")
        instances = self.services.segmenter.segment(frame)
        frames = list(self.bb.get(keys.DETECT_FRAMES) or [])
        frames.append((frame, instances))
        self.bb.set(keys.DETECT_FRAMES, frames)
        self.emit_frame(frame, instances, "detect")
        self.event("detect_frame", instances=len(instances))
        return self.ok(f"{len(instances)} instances")
