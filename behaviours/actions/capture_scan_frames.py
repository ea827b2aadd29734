from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour
from hardware.interfaces import CameraError


class CaptureScanFrames(MissionBehaviour):
    """Capture a frame (with its arm pose) at each of CAPTURE_TIMES while the scan runs (beside
    ExecuteTrajectory in a Parallel). A dropped frame is skipped and counted.

    RUNNING until every capture time has passed; then SUCCESS (fusion decides whether enough views came).
    Reads CAPTURE_TIMES; writes SCAN_FRAMES.
    """

    reads = (keys.CAPTURE_TIMES,)
    writes = (keys.SCAN_FRAMES,)

    def __init__(self, name: str = "CaptureScanFrames") -> None:
        super().__init__(name)
        self.t0 = 0.0
        self.times: list[float] = []
        self.frames: list = []
        self.dropped = 0

    def initialise(self) -> None:
        self.t0 = self.now()
        self.times = list(self.bb.get(keys.CAPTURE_TIMES) or [])
        self.frames, self.dropped = [], 0
        self.bb.set(keys.SCAN_FRAMES, [])

    def update(self) -> Status:
        elapsed = self.now() - self.t0
        while self.times and self.times[0] <= elapsed + 1e-9:
            self.times.pop(0)
            try:
                self.frames.append(self.hardware.camera.capture())
            except CameraError:
                self.dropped += 1
        self.bb.set(keys.SCAN_FRAMES, list(self.frames))
        if self.times:
            self.feedback_message = f"{len(self.frames)} frames"
            return Status.RUNNING
        self.event("scan_frames", frames=len(self.frames), dropped=self.dropped)
        return self.ok(f"{len(self.frames)} frames, {self.dropped} dropped")
