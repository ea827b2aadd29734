"""The tick loop: sets the tree up on the hardware, ticks it, advances the simulated clock (on the fake),
logs every step's transitions to the report, and builds the summary."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import py_trees
from py_trees.common import Status

from behaviours import keys
from behaviours.base import MissionServices
from behaviours.record import MissionRecord, RegionEnd
from core.frames import BASE, END_EFFECTOR, SHEARS_TCP
from hardware.interfaces import Hardware
from trees.mission_tree import create_mission_tree, initialise_blackboard

_LINK_FRAMES = (BASE, "shoulder_link", "half_arm_1_link", "half_arm_2_link", "forearm_link",
                "spherical_wrist_1_link", "spherical_wrist_2_link", "bracelet_link", END_EFFECTOR, SHEARS_TCP)


@dataclass
class MissionResult:
    outcome: str  # completed / aborted / timeout / stopped
    reason: str
    robot_time_s: float
    compute_time_s: float
    record: MissionRecord
    ticks: int
    summary: dict = field(default_factory=dict)
    rules: object = None  # the rules stage (its per-region plans feed the evaluation)

    @property
    def ok(self) -> bool:
        return self.outcome == "completed"


class MissionRunner:
    """Runs the mission tree to its end on any ``Hardware``.

    ``advance``: called after every tick with the tick period; on the fake it advances the simulated clock,
    on the robot it sleeps. ``sim_time``: a callable giving the seconds the simulator itself spent
    (rendering, refereeing), subtracted from the compute time.
    """

    def __init__(self, hardware: Hardware, services: MissionServices, advance: Callable[[float], None],
                 sim_time: Callable[[], float] | None = None, recorder: Callable[[dict], None] | None = None) -> None:
        py_trees.blackboard.Blackboard.clear()
        self.hardware = hardware
        self.services = services
        self.advance = advance
        self.sim_time = sim_time or (lambda: 0.0)
        self.bb = initialise_blackboard()
        self.tree = py_trees.trees.BehaviourTree(create_mission_tree(services.mission))
        self.recorder = recorder
        if recorder is not None:
            services.log.subscribe(recorder)
        self._ended: set[int] = set()  # the regions whose end services.region_ends was told
        services.region_ends.add(lambda end: self._ended.add(end.region.id))
        self.tree.setup(hardware=hardware, services=services, recorder=recorder)
        self._stop_requested = False
        self._ticks = 0
        self._emit_structure()
        self._last_status: dict[str, Status] = {}
        self.tree.add_post_tick_handler(self._log_transitions)

    # ------------------------------------------------------------------ operator
    def pause(self) -> None:
        self.bb.set(keys.PAUSED, True)
        self.services.log.emit("operator", self.hardware.clock.now(), action="pause")

    def resume(self) -> None:
        self.bb.set(keys.PAUSED, False)
        self.services.log.emit("operator", self.hardware.clock.now(), action="resume")

    def request_stop(self) -> None:
        self._stop_requested = True

    @property
    def record(self) -> MissionRecord:
        return self.bb.get(keys.RECORD)

    def current_step(self) -> str:
        tip = self.tree.tip()
        return "" if tip is None else f"{tip.name}: {tip.feedback_message}" if tip.feedback_message else tip.name

    # ------------------------------------------------------------------ loop
    def _emit_structure(self) -> None:
        nodes: list[dict] = []
        edges: list[tuple[str, str]] = []
        for node in self.tree.root.iterate():
            nodes.append({"id": str(node.id), "name": node.name, "type": type(node).__name__})
            edges.extend((str(node.id), str(c.id)) for c in node.children)
        self.services.log.emit("tree", self.hardware.clock.now(), nodes=nodes, edges=edges)

    def _log_transitions(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Per tick: the leaves that finished (``step`` events) and every status change (a ``tick`` event
        the recorder draws the tree from), with the arm's link positions."""
        log, now = self.services.log, self.hardware.clock.now()
        self._ticks += 1
        if not log.active:
            return
        changed = []
        for node in tree.root.iterate():
            key = str(node.id)
            prev = self._last_status.get(key)
            if node.status != prev:
                changed.append((key, node.status.value, node.feedback_message))
                if node.status in (Status.SUCCESS, Status.FAILURE) and not node.children:
                    log.emit("step", now, step=node.name, status=node.status.value, message=node.feedback_message)
            self._last_status[key] = node.status
        q = self.hardware.arm.joint_state().q
        frames = self.services.robot.fk_frames(q, _LINK_FRAMES)
        links = [frames[f][:3, 3].round(4).tolist() for f in _LINK_FRAMES]
        log.emit("tick", now, tick=self._ticks, changed=changed, q=q.round(5).tolist(), links=links)

    def _end_open_regions(self, outcome: str) -> None:
        """Every region of the record ends once (``services.region_ends``): those the mission left unfinished end with
        it, the one it was in with its scan frames (the tree empties SCAN_FRAMES at each region's end)."""
        current = self.bb.get(keys.REGION)
        for r in self.record.regions:
            if r.id in self._ended:
                continue
            if current is not None and current.id == r.id:
                frames = tuple(self.bb.get(keys.SCAN_FRAMES) or ())
                end = RegionEnd(r, np.asarray(current.target, float), frames,
                                note=f"the mission ended ({outcome}) during this region")
            else:
                end = RegionEnd(r, note=f"not reached: the mission ended ({outcome})")
            self.services.region_ends.notify(end)

    def run(self, on_tick: Callable[[MissionRunner], None] | None = None) -> MissionResult:
        cfg = self.services.mission
        t_start = time.perf_counter()
        sim0 = self.sim_time()
        ticks = 0
        outcome, reason = "stopped", ""
        try:
            while True:
                self.tree.tick()
                ticks += 1
                status = self.tree.root.status
                if on_tick is not None:
                    on_tick(self)
                if status != Status.RUNNING:
                    rec = self.record
                    outcome = rec.outcome if rec.outcome != "running" else ("completed" if status == Status.SUCCESS
                                                                           else "failed")
                    reason = rec.reason
                    break
                if self._stop_requested:
                    outcome, reason = "stopped", "stopped by the operator"
                    break
                if self.hardware.clock.now() > cfg.timeout_s:
                    outcome, reason = "timeout", f"robot time beyond {cfg.timeout_s:.0f} s"
                    break
                self.advance(cfg.tick_s)
        finally:
            if outcome in ("stopped", "timeout"):
                self.tree.interrupt()
                self.hardware.arm.stop()
            self.services.jobs.shutdown()
        wall = time.perf_counter() - t_start
        compute = max(0.0, wall - (self.sim_time() - sim0))
        rec = self.record
        rec.outcome = outcome
        rec.reason = reason
        self._end_open_regions(outcome)
        result = MissionResult(outcome, reason, self.hardware.clock.now(), compute, rec, ticks)
        result.rules = self.services.rules
        return result
