"""The tick loop: sets the tree up on the hardware, ticks it, advances the simulated clock (on the fake),
logs every step's transitions to the report, and builds the summary.

Every way a mission stops early goes through the tree's one SafeStop (``trees.mission_tree``): the runner writes
why into STOP (the operator's stop, SIGINT / SIGTERM, the mission timeout, an internal error) and ticks on until
the safe stop has stopped the arm, opened the shears and backed out. A signal that arrives during a long tick cuts
the tick short, so the stop acts within a fraction of a second whatever the tree is doing. Only when the safe stop
itself cannot end (an error inside it, or beyond ``mission.safe_stop_timeout_s``) does the runner halt the arm and open
the shears directly."""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
import py_trees
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.wait_while_paused import WaitWhilePaused
from behaviours.base import MissionServices
from behaviours.record import MissionRecord, RegionEnd
from core.frames import BASE, END_EFFECTOR, SHEARS_TCP
from hardware.interfaces import Hardware, HardwareError, ShearsState
from mission.outcome import FINISHED
from trees.composites import PauseHold
from trees.mission_tree import create_mission_tree, initialise_blackboard

logger = logging.getLogger(__name__)

_LINK_FRAMES = (BASE, "shoulder_link", "half_arm_1_link", "half_arm_2_link", "forearm_link",
                "spherical_wrist_1_link", "spherical_wrist_2_link", "bracelet_link", END_EFFECTOR, SHEARS_TCP)


class _StopNow(BaseException):
    """Raised by the signal handler inside a tick: the tick is cut short and the safe stop runs (a BaseException, so
    that no ``except Exception`` on the way swallows it)."""


@dataclass
class MissionResult:
    outcome: str  # one of mission.outcome.OUTCOMES
    reason: str
    robot_time_s: float
    compute_time_s: float
    record: MissionRecord
    ticks: int
    summary: dict = field(default_factory=dict)
    rules: object = None  # the rules stage (its per-region plans feed the evaluation)
    paused_s: float = 0.0  # robot time the operator held the mission paused (not counted by the timeout)
    final_state: dict = field(default_factory=dict)  # the arm and the shears as the mission left them
    compute_blocking_s: float = 0.0  # the compute the arm stood still for (ticks that began with it at rest)

    @property
    def cycle_time_s(self) -> float:
        """What the operator waits for, pauses left out: the robot time, plus the compute the arm stood still for
        (on the fake that compute runs with the clock stopped; on the robot the arm would wait for it)."""
        return self.robot_time_s - self.paused_s + self.compute_blocking_s

    @property
    def ok(self) -> bool:
        """The whole vine was pruned: every region processed, every cut made."""
        return self.outcome == "completed"

    @property
    def finished(self) -> bool:
        """The mission ran to its end (``completed`` or ``completed_with_misses``), not stopped."""
        return self.outcome in FINISHED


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
        self._halt_reason = ""  # why the safe stop is cut short ("" while it is not)
        self._in_tick = False
        self._signalled: str | None = None  # a signal's stop, logged by the loop (a handler must not write the log)
        self._held_s = 0.0  # robot time spent held at a pause point
        self._logged_q: np.ndarray | None = None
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

    def request_stop(self, reason: str = "stopped by the operator", outcome: str = "stopped", log: bool = True) -> None:
        """Stop the mission safely (from any thread): the tree's SafeStop runs at the next tick. A request while a safe
        stop already runs cuts it short: the runner halts the arm where it is and opens the shears. ``log`` False: the
        caller (a signal handler, which may interrupt a write to the event log) leaves the event to the loop."""
        if self.bb.get(keys.STOP) is None:
            self.bb.set(keys.STOP, {"outcome": outcome, "reason": reason})
            if log:
                self.services.log.emit("operator", self.hardware.clock.now(), action="stop", reason=reason)
            else:
                self._signalled = reason
        else:
            self._halt_reason = self._halt_reason or f"{reason} during the safe stop"

    def _log_signal(self) -> None:
        """Log the stop a signal latched since the last call (its handler does not write the log)."""
        if self._signalled is not None:
            self.services.log.emit("operator", self.hardware.clock.now(), action="stop", reason=self._signalled)
            self._signalled = None

    def _on_signal(self, signum: int, _frame) -> None:
        first = self.bb.get(keys.STOP) is None
        name = signal.Signals(signum).name
        self.request_stop(f"stopped by {name}", log=False)
        if self._in_tick and first:  # cut the tick short: the safe stop must act now
            raise _StopNow(name)

    @contextlib.contextmanager
    def signals_stop(self, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
        """While inside, ``signals`` stop the mission safely (``request_stop``), cutting a long tick short; the previous
        handlers are restored after. Outside the main thread (where Python cannot take signals) it does nothing."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = {s: signal.signal(s, self._on_signal) for s in signals}
        try:
            yield
        finally:
            for s, h in previous.items():
                signal.signal(s, h)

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
        changed: list[tuple[str, str, str]] = []
        for node in tree.root.iterate():
            key = str(node.id)
            prev = self._last_status.get(key)
            if node.status != prev:
                changed.append((key, node.status.value, node.feedback_message))
                if node.status in (Status.SUCCESS, Status.FAILURE) and not node.children:
                    log.emit("step", now, step=node.name, status=node.status.value, message=node.feedback_message)
            self._last_status[key] = node.status
        q = self.hardware.arm.joint_state().q
        if not changed and self._logged_q is not None and np.array_equal(q, self._logged_q):
            return  # nothing changed, the arm stands still (a pause, a wait): the last tick event still holds
        self._logged_q = q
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

    def _held(self) -> bool:
        """Whether the operator's pause holds the tree: at a pause point, or a motion stopped (``PauseHold``)."""
        tip = self.tree.tip()
        if isinstance(tip, PauseHold):
            return tip.holding and tip.status == Status.RUNNING
        return isinstance(tip, WaitWhilePaused) and tip.status == Status.RUNNING

    def _arm_moving(self) -> bool:
        return bool(np.max(np.abs(self.hardware.arm.joint_state().qd)) > 1e-6)

    def _tick(self) -> None:
        """One tick. A signal's ``_StopNow`` cuts it short and leaves the tree interrupted with the stop latched: the
        next tick runs the safe stop. An error inside it is logged with its traceback and stops the mission safely the
        same way; an error during the safe stop itself makes the runner halt the arm (``_halt_reason``)."""
        self._log_signal()
        self._in_tick = True
        ticked = False
        try:
            self.tree.tick()
            ticked = True
        except _StopNow:
            if not ticked:  # cut short (a signal just after a whole tick leaves it as it ended)
                self.tree.interrupt()
        except Exception as e:  # an internal error: the safe stop takes over (the arm never runs on unattended)
            what = f"internal error: {type(e).__name__}: {e}"
            logger.error("%s\n%s", what, traceback.format_exc())
            self.services.log.emit("internal_error", self.hardware.clock.now(), error=what,
                                   traceback=traceback.format_exc())
            self.tree.interrupt()
            if self.bb.get(keys.STOP) is None:
                self.request_stop(what, outcome="failed")
            else:
                self._halt_reason = self._halt_reason or f"{what} during the safe stop"
                rec = self.record
                rec.outcome, rec.reason = "failed", f"{self.bb.get(keys.STOP)['reason']}; then {what}"
        finally:
            self._in_tick = False

    def _halt(self, cfg) -> None:
        """The last resort when the safe stop cannot end: interrupt the tree, stop the arm, open the shears, and let
        the clock run until the arm is at rest (bounded)."""
        with contextlib.suppress(Exception):
            self.tree.interrupt()
        hw = self.hardware
        for act in (hw.arm.stop, hw.shears.open):
            try:
                act()
            except (HardwareError, RuntimeError, ValueError) as e:
                logger.error("halting: %s", e)
        for _ in range(int(10.0 / cfg.tick_s)):
            if np.max(np.abs(hw.arm.joint_state().qd)) <= 1e-6 and hw.shears.state() in (ShearsState.OPEN,
                                                                                          ShearsState.FAULT):
                break
            self.advance(cfg.tick_s)

    def final_state(self) -> dict:
        """The arm and the shears as the mission leaves them: at rest or not (the fastest joint), the shears' state,
        whether the shears are still in the canopy (ENGAGED), the e-stop and arm fault."""
        hw = self.hardware
        js, h = hw.arm.joint_state(), hw.arm.health()
        speed = float(np.max(np.abs(js.qd)))
        return {"arm_at_rest": speed <= 1e-3, "max_joint_speed_rad_s": round(speed, 5),
                "q": js.q.round(5).tolist(), "shears": hw.shears.state().value, "shears_fault": hw.shears.fault(),
                "in_canopy": self.bb.get(keys.ENGAGED) is not None, "estop": h.estop, "arm_fault": h.fault}

    def run(self, on_tick: Callable[[MissionRunner], None] | None = None) -> MissionResult:
        cfg = self.services.mission
        t_start = time.perf_counter()
        sim0 = self.sim_time()
        ticks = 0
        stopping_since: float | None = None
        blocking = 0.0  # compute of ticks that began with the arm at rest (and not paused): the arm waited for it
        try:
            while True:
                at_rest = not self._arm_moving() and not self._held()
                w0, s0 = time.perf_counter(), self.sim_time()
                self._tick()
                if at_rest:
                    blocking += max(0.0, time.perf_counter() - w0 - (self.sim_time() - s0))
                ticks += 1
                status = self.tree.root.status
                if on_tick is not None:
                    on_tick(self)
                if status not in (Status.RUNNING, Status.INVALID):
                    break
                now = self.hardware.clock.now()
                if self.bb.get(keys.STOP) is not None:
                    stopping_since = now if stopping_since is None else stopping_since
                    if not self._halt_reason and now - stopping_since > cfg.safe_stop_timeout_s:
                        self._halt_reason = f"the safe stop lasted beyond {cfg.safe_stop_timeout_s:.0f} s"
                    if self._halt_reason:
                        self.services.log.emit("halt", now, reason=self._halt_reason)
                        self._halt(cfg)
                        rec = self.record
                        if rec.outcome in ("running", ""):
                            rec.outcome = self.bb.get(keys.STOP)["outcome"]
                            rec.reason = f"{self.bb.get(keys.STOP)['reason']} (the safe stop was cut short: {self._halt_reason})"
                        break
                elif now - self._held_s > cfg.timeout_s:
                    self.request_stop(f"robot time beyond {cfg.timeout_s:.0f} s", outcome="timeout")
                if self._held():  # paused: pace to wall time, and the timeout's clock stands still
                    self._held_s += cfg.tick_s
                    time.sleep(cfg.tick_s)
                self.advance(cfg.tick_s)
        except BaseException:
            self._halt(cfg)
            raise
        finally:
            self.services.jobs.shutdown()
        self._log_signal()  # a signal during the last tick
        wall = time.perf_counter() - t_start
        compute = max(0.0, wall - (self.sim_time() - sim0) - self._held_s)
        rec = self.record
        stop = self.bb.get(keys.STOP)
        if rec.outcome in ("running", ""):  # cut short by the runner, or a tree that ended without EndMission
            rec.outcome, rec.reason = (stop["outcome"], stop["reason"]) if stop else ("failed", "the tree ended early")
        final = self.final_state()
        self.services.log.emit("final_state", self.hardware.clock.now(), **final)
        self._end_open_regions(rec.outcome)
        result = MissionResult(rec.outcome, rec.reason, self.hardware.clock.now(), compute, rec, ticks,
                               paused_s=self._held_s, final_state=final, compute_blocking_s=blocking)
        result.rules = self.services.rules
        return result
