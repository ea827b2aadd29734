from __future__ import annotations

from py_trees.common import Status

from behaviours.base import MissionBehaviour


class IsSet(MissionBehaviour):
    """Gate of an optional branch: SUCCESS when blackboard ``key`` holds a value (not None), FAILURE otherwise."""

    def __init__(self, name: str, key: str) -> None:
        self.key = key
        self.reads = (key,)  # registered by MissionBehaviour.__init__
        super().__init__(name)

    def update(self) -> Status:
        set_ = self.bb.get(self.key) is not None
        self.feedback_message = f"{self.key} {'set' if set_ else 'unset'}"
        return Status.SUCCESS if set_ else Status.FAILURE
