from __future__ import annotations

from typing import Any

from py_trees.common import Status

from behaviours import keys
from behaviours.base import JobBehaviour
from hardware.interfaces import CameraError
from perception.regions import frame_points
from planning.scene import DepthView


class CaptureDetectFrame(JobBehaviour):
    """Capture one frame at the current (detect) pose and segment it; appended to DETECT_FRAMES (unless
    ``for_regions`` is off: a view of the canopy above the cordon, taken only for the planning scene). Its depth
    joins the planning scene (the whole vine as the camera sees it), and what it saw through counts against the
    scene's row keep-out (``PerceivedScene.see``). The capture and the segmentation run as a job (a frame can take
    a camera's frame period to come and a network long to segment); the scene and the blackboard change on the
    tree's thread, when it is done.

    SUCCESS with the frame stored; FAILURE ``camera_failed`` when no frame could be had after
    ``retries`` attempts (one a tick). RUNNING while the job runs or between attempts. Reads/writes DETECT_FRAMES.
    """

    reads = (keys.DETECT_FRAMES,)
    writes = (keys.DETECT_FRAMES,)
    error_code = keys.CAMERA_FAILED

    def __init__(self, name: str = "CaptureDetectFrame", retries: int = 3, for_regions: bool = True) -> None:
        super().__init__(name)
        self.retries = retries
        self.for_regions = for_regions
        self._tries = 0
        self._retry_next_tick = False

    def initialise(self) -> None:
        self._tries = 0
        self._retry_next_tick = False
        super().initialise()

    def start(self):
        self._tries += 1
        camera, segmenter, for_regions = self.hardware.camera, self.services.segmenter, self.for_regions

        def job() -> tuple[Any, list | None] | CameraError:
            try:
                frame = camera.capture()
            except CameraError as e:
                return e  # not raised: the leaf retries it on the next tick
            return frame, (segmenter.segment(frame) if for_regions else None)

        return job

    def update(self) -> Status:
        if self._retry_next_tick:  # the last attempt found no frame: try again, one attempt a tick
            self._retry_next_tick = False
            self._job = self.services.jobs.submit(self.start())
        return super().update()

    def finish(self, result) -> Status:
        if isinstance(result, CameraError):
            if self._tries < self.retries:
                self.feedback_message = f"camera: {result}, retrying"
                self._retry_next_tick = True
                return Status.RUNNING
            return self.fail(keys.CAMERA_FAILED, str(result))
        frame, instances = result
        scene = self.services.scene
        scene.add_points(frame_points(frame), "detect")
        k = frame.intrinsics
        scene.see([DepthView(frame.depth_m, k.fx, k.fy, k.cx, k.cy, frame.T_base_camera)],
                  (self.services.fusion.view.min_depth_m, self.services.fusion.view.max_depth_m))
        if instances is None:
            self.emit_frame(frame, None, "detect")
            self.event("detect_frame", instances=0, for_regions=False)
            return self.ok("depth for the planning scene")
        frames = list(self.bb.get(keys.DETECT_FRAMES) or [])
        frames.append((frame, instances))
        self.bb.set(keys.DETECT_FRAMES, frames)
        self.emit_frame(frame, instances, "detect")
        self.event("detect_frame", instances=len(instances))
        return self.ok(f"{len(instances)} instances")
