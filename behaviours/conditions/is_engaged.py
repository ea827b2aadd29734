from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class IsEngaged(MissionBehaviour):
    """SUCCESS when the shears are on (or moving to) a cut, i.e. the arm is inside the canopy. Reads ENGAGED."""

    reads = (keys.ENGAGED,)

    def update(self) -> Status:
        return Status.SUCCESS if self.bb.get(keys.ENGAGED) is not None else Status.FAILURE
