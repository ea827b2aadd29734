from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class NoteRecovery(MissionBehaviour):
    """Record that a recovery branch runs (in the region's and the cut's record and the event log).
    Always SUCCESS. Reads REGION, CUT."""

    reads = (keys.REGION, keys.CUT)
    writes = (keys.RECORD,)

    def __init__(self, name: str, recovery: str) -> None:
        super().__init__(name)
        self.recovery = recovery

    def update(self) -> Status:
        self.record.note_recovery(self.current_region(), self.bb.get(keys.CUT), self.recovery)
        self.event("recovery", name=self.recovery)
        return Status.SUCCESS
