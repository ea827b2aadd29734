from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class IsError(MissionBehaviour):
    """Gate of a recovery branch: SUCCESS when ERROR is one of ``codes``, FAILURE otherwise. Reads ERROR."""

    reads = (keys.ERROR,)

    def __init__(self, name: str, codes: tuple[str, ...]) -> None:
        super().__init__(name)
        self.codes = codes

    def update(self) -> Status:
        err = self.bb.get(keys.ERROR)
        self.feedback_message = f"error {err}"
        return Status.SUCCESS if err in self.codes else Status.FAILURE
