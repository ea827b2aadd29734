from __future__ import annotations

from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionBehaviour


class IsError(MissionBehaviour):
    """Gate of a recovery branch: SUCCESS when ERROR is one of ``codes`` or a kind of one (``plan_failed:ik`` matches
    ``plan_failed``; ``plan_failed:ik`` matches only itself), FAILURE otherwise. Reads ERROR."""

    reads = (keys.ERROR,)

    def __init__(self, name: str, codes: tuple[str, ...]) -> None:
        super().__init__(name)
        self.codes = codes

    def update(self) -> Status:
        err = self.bb.get(keys.ERROR)
        self.feedback_message = f"error {err}"
        return Status.SUCCESS if any(keys.matches(err, c) for c in self.codes) else Status.FAILURE
