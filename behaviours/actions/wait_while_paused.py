from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class WaitWhilePaused(MissionBehaviour):
    """A safe point of the mission: RUNNING while the operator has paused it (PAUSED), SUCCESS otherwise."""

    reads = (keys.PAUSED,)

    def update(self) -> Status:
        if self.bb.get(keys.PAUSED):
            self.feedback_message = "paused by the operator"
            return Status.RUNNING
        return Status.SUCCESS
