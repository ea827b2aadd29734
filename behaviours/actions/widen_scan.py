from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class WidenScan(MissionBehaviour):
    """Recovery: widen the scan pattern for a rescan (SCAN_SCALE *= ``mission.rescan_scale``).

    SUCCESS (the rescan may go ahead); FAILURE when ``mission.max_rescans`` rescans were already made.
    Reads/writes SCAN_SCALE.
    """

    reads = (keys.SCAN_SCALE, keys.REGION)
    writes = (keys.SCAN_SCALE, keys.RECORD)

    def update(self) -> Status:
        cfg = self.services.mission
        scale = float(self.bb.get(keys.SCAN_SCALE) or 1.0)
        if scale >= cfg.rescan_scale ** cfg.max_rescans - 1e-9:
            return self.fail(keys.TOO_FEW_VIEWS, "no rescan left")
        self.bb.set(keys.SCAN_SCALE, scale * cfg.rescan_scale)
        self.record.note_recovery(self.current_region(), None, "rescan_wider")
        self.event("recovery", name="rescan_wider", scale=scale * cfg.rescan_scale)
        return self.ok(f"scan scale {scale * cfg.rescan_scale:.2f}")
