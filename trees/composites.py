"""Control-flow nodes the mission needs beyond py_trees': a Nav2-style RecoveryNode, a ForEach loop and the pause hold."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import py_trees
from py_trees.common import Access, Status

from behaviours import keys
from behaviours.base import Hardware, MissionServices  # the hardware's type, as the leaves know it


class RecoveryNode(py_trees.composites.Composite):
    """Children ``[task, recovery]`` (Nav2's RecoveryNode). The task is ticked; on SUCCESS the node
    succeeds. On FAILURE the recovery is ticked, if fewer than ``max_retries`` recoveries were made: when it
    succeeds the task is run again, when it fails (e.g. its gate does not match the error) the node fails.
    Nothing is retried without a bound."""

    def __init__(self, name: str, task: py_trees.behaviour.Behaviour, recovery: py_trees.behaviour.Behaviour,
                 max_retries: int) -> None:
        super().__init__(name, [task, recovery])
        self.max_retries = max_retries
        self.retries = 0
        self._recovering = False

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            for child in self.children:
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            self.retries, self._recovering = 0, False
            self.current_child = self.children[0]
        while True:
            child = self.children[1] if self._recovering else self.children[0]
            self.current_child = child
            yield from child.tick()
            if child.status == Status.RUNNING:
                self.status = Status.RUNNING
                yield self
                return
            if not self._recovering:
                if child.status == Status.SUCCESS:
                    self.stop(Status.SUCCESS)
                    yield self
                    return
                if self.retries >= self.max_retries:
                    self.feedback_message = f"gave up after {self.retries} recoveries"
                    self.stop(Status.FAILURE)
                    yield self
                    return
                self._recovering = True
                self.retries += 1
                continue
            # the recovery finished
            self._recovering = False
            if child.status == Status.FAILURE:
                self.stop(Status.FAILURE)
                yield self
                return
            self.children[0].stop(Status.INVALID)  # run the task afresh

    def stop(self, new_status: Status = Status.INVALID) -> None:
        for child in self.children:
            if child.status != Status.INVALID:
                child.stop(Status.INVALID)
        super().stop(new_status)


class ForEach(py_trees.composites.Composite):
    """Run the single child once for each item of the list at ``items_key``, writing the item to
    ``item_key`` first. The child's SUCCESS or FAILURE both move on (its own branches record what
    happened); the loop succeeds when the list is exhausted (an empty list succeeds at once). Items appended
    to the list on the blackboard while the loop runs are taken after the others (an item appended again is
    taken again)."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, items_key: str, item_key: str) -> None:
        super().__init__(name, [child])
        self.items_key, self.item_key = items_key, item_key
        self.bb = self.attach_blackboard_client(name=name)
        self.bb.register_key(key=items_key, access=Access.READ)
        self.bb.register_key(key=item_key, access=Access.WRITE)
        self.index = 0
        self.items: list = []
        self._taken = 0  # how much of the blackboard's list the loop has taken

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        child = self.children[0]
        if self.status != Status.RUNNING:
            if child.status != Status.INVALID:
                child.stop(Status.INVALID)
            self.items = list(self.bb.get(self.items_key) or [])
            self._taken = len(self.items)
            self.index = 0
            if self.items:
                self.bb.set(self.item_key, self.items[0])
        while self.index < len(self.items):
            self.current_child = child
            yield from child.tick()
            if child.status == Status.RUNNING:
                self.status = Status.RUNNING
                self.feedback_message = f"{self.index + 1}/{len(self.items)}"
                yield self
                return
            child.stop(Status.INVALID)
            self.index += 1
            # items appended to the list while the loop runs (regions found in a scan, a deferred cut) join it
            now = list(self.bb.get(self.items_key) or [])
            self.items.extend(now[self._taken:])
            self._taken = len(now)
            if self.index < len(self.items):
                self.bb.set(self.item_key, self.items[self.index])
        self.bb.set(self.item_key, None)
        self.stop(Status.SUCCESS)
        yield self


class PauseHold(py_trees.decorators.Decorator):
    """A motion the operator's pause stops within one tick. While PAUSED is set the child (a plan and the motion it
    makes) is stopped (RUNNING -> INVALID: a motion under way slows to rest on its own path, a planning job is
    cancelled) and this node stays RUNNING, holding, until PAUSED is cleared and the arm is at rest; then the child
    starts again from its beginning, so its plan is made from where the arm stopped. Not paused: the child's status.
    Reads PAUSED; needs ``hardware`` (the arm) and ``services`` (the event log) at setup."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, paused_key: str = keys.PAUSED) -> None:
        super().__init__(name=name, child=child)
        self.paused_key = paused_key
        self.bb = self.attach_blackboard_client(name=name)
        self.bb.register_key(key=paused_key, access=Access.READ)
        self.hardware: Hardware | None = None
        self.services: MissionServices | None = None
        self.holding = False

    def setup(self, **kwargs) -> None:
        self.hardware, self.services = kwargs.get("hardware"), kwargs.get("services")
        if self.hardware is None or self.services is None:
            raise RuntimeError(f"{self.name}: setup needs hardware= and services=")

    def _arm_moving(self) -> bool:
        assert self.hardware is not None  # setup
        arm = self.hardware.arm
        return bool(np.max(np.abs(arm.joint_state().qd)) > 1e-6) and not arm.health().estop

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        if self.status != Status.RUNNING:
            self.holding = False
        paused = bool(self.bb.get(self.paused_key))
        if paused or self.holding:
            if self.hardware is None or self.services is None:
                raise RuntimeError(f"{self.name}: ticked before setup")
            now = self.hardware.clock.now()
            if not self.holding:
                self.holding = True
                interrupted = self.decorated.status == Status.RUNNING
                if interrupted:
                    self.decorated.stop(Status.INVALID)
                self.services.log.emit("pause_hold", now, node=self.name, interrupted=interrupted)
            if paused or self._arm_moving():
                self.feedback_message = "paused: holding" if paused else "resuming: the arm comes to rest"
                self.status = Status.RUNNING
                yield self
                return
            self.holding = False
            self.services.log.emit("pause_resume", now, node=self.name)
            if self.decorated.status != Status.INVALID:
                self.decorated.stop(Status.INVALID)  # afresh: planned again from where the arm is
        yield from super().tick()

    def update(self) -> Status:
        return self.decorated.status
