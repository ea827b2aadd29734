"""The tree's own composites: ForEach takes the items appended while it runs."""

from __future__ import annotations

import py_trees
from py_trees.common import Access, Status

from trees.composites import ForEach


class _Visit(py_trees.behaviour.Behaviour):
    """Records the item; on item 2, appends item 10 to the list (a region found in a scan)."""

    def __init__(self, seen: list) -> None:
        super().__init__("Visit")
        self.seen = seen
        self.bb = self.attach_blackboard_client(name="Visit")
        self.bb.register_key(key="/items", access=Access.WRITE)
        self.bb.register_key(key="/item", access=Access.READ)

    def update(self) -> Status:
        item = self.bb.get("/item")
        self.seen.append(item)
        if item == 2:
            self.bb.set("/items", [*self.bb.get("/items"), 10])
        return Status.SUCCESS if item != 3 else Status.FAILURE


def test_for_each_visits_every_item_and_those_added_on_the_way() -> None:
    py_trees.blackboard.Blackboard.clear()
    seen: list = []
    bb = py_trees.blackboard.Client(name="test")
    bb.register_key(key="/items", access=Access.WRITE)
    bb.set("/items", [1, 2, 3])
    loop = ForEach("Loop", _Visit(seen), "/items", "/item")
    loop.tick_once()
    assert loop.status == Status.SUCCESS and seen == [1, 2, 3, 10]  # a failing item moves on too
    bb.set("/items", [])
    seen.clear()
    loop.tick_once()
    assert loop.status == Status.SUCCESS and seen == []
