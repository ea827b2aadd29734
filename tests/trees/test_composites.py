"""The tree's own composites: ForEach takes the items appended while it runs."""

from __future__ import annotations

import py_trees
from py_trees.common import Access, Status

from trees.composites import ForEach, RecoveryNode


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


class _Scripted(py_trees.behaviour.Behaviour):
    """Returns the statuses of ``script`` in turn (the last one for ever), counting its ticks."""

    def __init__(self, name: str, script: list[Status]) -> None:
        super().__init__(name)
        self.script, self.ticks = list(script), 0

    def update(self) -> Status:
        self.ticks += 1
        return self.script[min(self.ticks, len(self.script)) - 1]


def test_recovery_node_succeeds_with_its_task_and_does_not_recover() -> None:
    task, recovery = _Scripted("Task", [Status.SUCCESS]), _Scripted("Recover", [Status.SUCCESS])
    node = RecoveryNode("Node", task, recovery, max_retries=2)
    node.tick_once()
    assert node.status == Status.SUCCESS and (task.ticks, recovery.ticks) == (1, 0)


def test_recovery_node_retries_the_task_after_each_successful_recovery_up_to_its_bound() -> None:
    task, recovery = _Scripted("Task", [Status.FAILURE]), _Scripted("Recover", [Status.SUCCESS])
    node = RecoveryNode("Node", task, recovery, max_retries=2)
    node.tick_once()
    assert node.status == Status.FAILURE and (task.ticks, recovery.ticks) == (3, 2)
    assert node.feedback_message == "gave up after 2 recoveries"


def test_recovery_node_fails_when_its_recovery_does_not_apply_and_recovers_again_after_success() -> None:
    task, gate = _Scripted("Task", [Status.FAILURE, Status.SUCCESS]), _Scripted("NotThisError", [Status.FAILURE])
    node = RecoveryNode("Node", task, gate, max_retries=3)
    node.tick_once()
    assert node.status == Status.FAILURE and (task.ticks, gate.ticks) == (1, 1)
    task, recovery = _Scripted("Task", [Status.FAILURE, Status.SUCCESS]), _Scripted("Recover", [Status.SUCCESS])
    node = RecoveryNode("Node", task, recovery, max_retries=1)
    node.tick_once()
    assert node.status == Status.SUCCESS and (task.ticks, recovery.ticks) == (2, 1)


def test_recovery_node_stays_running_with_a_running_child_and_a_new_run_starts_its_count_afresh() -> None:
    task, recovery = _Scripted("Task", [Status.FAILURE, Status.RUNNING, Status.FAILURE]), _Scripted("Recover", [Status.SUCCESS])
    node = RecoveryNode("Node", task, recovery, max_retries=1)
    node.tick_once()
    assert node.status == Status.RUNNING and node.retries == 1 and task.status == Status.RUNNING
    node.tick_once()
    assert node.status == Status.FAILURE  # the task failed again, no recovery left
    node.tick_once()  # a new run: its recoveries count from 0 (the task fails on, each retry used once)
    assert node.retries == 1 and recovery.ticks == 2
