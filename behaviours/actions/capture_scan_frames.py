from __future__ import annotations

from concurrent.futures import Future
from typing import Any

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from hardware.interfaces import CameraError


class CaptureScanFrames(MissionBehaviour):
    """Capture a frame (with its arm pose) at each of CAPTURE_TIMES while the scan runs (beside
    ExecuteTrajectory in a Parallel). Each capture runs as a job, so that the tree keeps ticking while a frame comes
    (on the robot the camera's next frame; on the fake a render); the frames join SCAN_FRAMES in capture order as their
    jobs end. A dropped frame is skipped and counted.

    RUNNING until every capture time has passed and every capture has ended; then SUCCESS (fusion decides whether
    enough views came). Preempted, it cancels the captures not yet started. ``append``: the frames go after those
    already in SCAN_FRAMES (a follow-up scan of the same region) instead of replacing them. Reads CAPTURE_TIMES,
    SCAN_FRAMES; writes SCAN_FRAMES.
    """

    reads = (keys.CAPTURE_TIMES, keys.SCAN_FRAMES)
    writes = (keys.SCAN_FRAMES,)

    def __init__(self, name: str = "CaptureScanFrames", append: bool = False) -> None:
        super().__init__(name)
        self.append = append
        self.before: list = []
        self.t0 = 0.0
        self.times: list[float] = []
        self.frames: list = []
        self.pending: list[Future] = []
        self.dropped = 0

    def initialise(self) -> None:
        self.t0 = self.now()
        self.times = list(self.bb.get(keys.CAPTURE_TIMES) or [])
        self.frames, self.pending, self.dropped = [], [], 0
        self.before = list(self.bb.get(keys.SCAN_FRAMES) or []) if self.append else []
        self.bb.set(keys.SCAN_FRAMES, list(self.before))

    def _capture(self) -> Any:
        try:
            return self.hardware.camera.capture()
        except CameraError as e:
            return e  # not raised: a dropped frame is counted, not a failure

    def update(self) -> Status:
        elapsed = self.now() - self.t0
        while self.times and self.times[0] <= elapsed + 1e-9:
            self.times.pop(0)
            self.pending.append(self.services.jobs.submit(self._capture))
        while self.pending and self.pending[0].done():  # in capture order
            result = self.pending.pop(0).result()
            if isinstance(result, CameraError):
                self.dropped += 1
            else:
                self.frames.append(result)
        self.bb.set(keys.SCAN_FRAMES, self.before + self.frames)
        if self.times or self.pending:
            self.feedback_message = f"{len(self.frames)} frames"
            return Status.RUNNING
        self.event("scan_frames", frames=len(self.frames), dropped=self.dropped, appended=self.append)
        return self.ok(f"{len(self.frames)} frames, {self.dropped} dropped")

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            for job in self.pending:
                job.cancel()
            self.pending = []
