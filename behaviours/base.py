"""The base of the mission's leaves: blackboard access, injected hardware and services, error codes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status

from behaviours import keys
from behaviours.config import MissionConfig
from behaviours.jobs import InlineJobs
from behaviours.record import MissionRecord, RegionEnd
from core.frames import SHEARS_TCP
from core.observers import Observers
from hardware.interfaces import Hardware
from perception.types import CLASS_IDS


@dataclass
class MissionServices:
    """What the mission's leaves need beyond the hardware; given to ``tree.setup(services=...)``.

    ``robot``: RobotModel; ``planning``: PlanningConfig; ``scene``: PerceivedScene; ``segmenter``: a
    perception Segmenter; ``fusion``: FusionConfig; ``rules``: the rules stage (a callable
    ``(fusion, region, regions, views=None) -> perception.rules_stage.RulesOutcome``, ``views`` the scan's
    (frames, instances per frame); ``rules.follow_up_of(fusion, region) -> RulesOutcome`` for follow-up scans);
    ``log``: the report's EventLog; ``jobs``:
    InlineJobs or ThreadJobs; ``mission``: MissionConfig; ``region_ends``: observers of every region's end, each called
    with a ``behaviours.record.RegionEnd`` (the report's region pictures); they must change nothing; ``planner_wrap``:
    called with every MotionPlanner a leaf makes, returns the planner to use (the fake's injected planning failures).
    """

    robot: Any
    planning: Any
    scene: Any
    segmenter: Any
    fusion: Any
    rules: Any
    log: Any
    mission: MissionConfig
    jobs: Any = None
    region_ends: Observers[Callable[[RegionEnd], None]] = field(default_factory=Observers)
    planner_wrap: Callable[[Any], Any] | None = None  # wraps every MotionPlanner the leaves make (fault injection)

    def __post_init__(self) -> None:
        self.jobs = self.jobs or InlineJobs()


class MissionBehaviour(py_trees.behaviour.Behaviour):
    """A leaf with declared blackboard keys; ``setup`` takes ``hardware=`` and ``services=``.

    Every leaf reads RECORD (the mission record) and writes ERROR and LAST_FAILURE (``fail``); a leaf that changes the
    record, or a cut or region in it, lists RECORD in ``writes``."""

    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=name)
        writes = set(self.writes) | {keys.ERROR, keys.LAST_FAILURE}
        for k in (set(self.reads) | {keys.RECORD}) - writes:
            self.bb.register_key(key=k, access=Access.READ)
        for k in writes:
            self.bb.register_key(key=k, access=Access.WRITE)
        self._hardware: Hardware | None = None
        self._services: MissionServices | None = None

    def setup(self, **kwargs: Any) -> None:
        hw, sv = kwargs.get("hardware"), kwargs.get("services")
        if not isinstance(hw, Hardware):
            raise KeyError(f"{self.name}: setup(hardware=...) must give the Arm/Shears/Camera/Clock bundle")
        if not isinstance(sv, MissionServices):
            raise KeyError(f"{self.name}: setup(services=...) must give MissionServices")
        self._hardware, self._services = hw, sv

    @property
    def hardware(self) -> Hardware:
        """The hardware given to ``setup``; a leaf ticked before ``setup`` raises naming itself."""
        if self._hardware is None:
            raise RuntimeError(f"{self.name}: ticked before setup(hardware=..., services=...)")
        return self._hardware

    @property
    def services(self) -> MissionServices:
        """The services given to ``setup`` (see ``hardware``)."""
        if self._services is None:
            raise RuntimeError(f"{self.name}: ticked before setup(hardware=..., services=...)")
        return self._services

    # ------------------------------------------------------------------ helpers
    @property
    def record(self) -> MissionRecord:
        return self.bb.get(keys.RECORD)

    def now(self) -> float:
        return self.hardware.clock.now()

    def event(self, kind: str, **data: Any) -> None:
        self.services.log.emit(kind, self.now(), step=self.name, **data)

    def emit_plan(self, res: Any, what: str) -> None:
        """Log a plan with the tool path it makes the blade centre follow (for the recorder and replay)."""
        q = res.trajectory.q
        idx = np.linspace(0, len(q) - 1, min(len(q), 60)).astype(int)
        path = [self.services.robot.fk(q[i], SHEARS_TCP)[:3, 3].round(4).tolist() for i in idx]
        self.event("plan", what=what, planner=res.planner, duration_s=round(res.trajectory.duration, 3), tool_path=path)

    def emit_frame(self, frame: Any, instances: list | None, role: str) -> None:
        """Log a frame (pose, intrinsics; the images too when the report keeps media or a recorder listens)."""
        log = self.services.log
        media = None
        if log.wants_media:
            arrays = {"rgb": frame.rgb, "depth_m": frame.depth_m}
            if instances is not None:
                seg = np.zeros(frame.depth_m.shape, np.uint8)
                for inst in sorted(instances, key=lambda i: i.score):
                    seg[inst.mask] = CLASS_IDS[inst.class_name]
                arrays["segmentation"] = seg
            media = log.save_arrays(f"frame_{log.count + 1:06d}", **arrays)
        K = frame.intrinsics
        self.event("frame", role=role, K=K.K.tolist(), width=K.width, height=K.height,
                   T_base_camera=np.round(frame.T_base_camera, 6).tolist(), stamp=frame.stamp, media=media)

    def fail(self, code: str, message: str) -> Status:
        """Write the error code recovery branches are gated on and the failure (LAST_FAILURE, with the region it
        happened in), log it, return FAILURE."""
        self.bb.set(keys.ERROR, code)
        self.feedback_message = f"{code}: {message}"
        region = self.current_region() if self.bb.exists(keys.RECORD) else None
        self.bb.set(keys.LAST_FAILURE, {"step": self.name, "code": code, "message": message,
                                        "region": None if region is None else region.id})
        self.event("failure", code=code, message=message)
        return Status.FAILURE

    def ok(self, message: str = "") -> Status:
        self.bb.set(keys.ERROR, None)
        self.feedback_message = message
        return Status.SUCCESS

    def current_region(self):  # RegionRecord of the current region, or None
        region = self.bb.get(keys.REGION) if keys.REGION in self.reads else None
        if region is None:
            return None
        try:
            return self.record.region(region.id)
        except KeyError:
            return None


class JobBehaviour(MissionBehaviour):
    """A leaf whose work runs as a job (planning, fusion, rules): ``start()`` reads the blackboard and the
    hardware at ``initialise`` and returns the work as a callable; ``finish(result)`` turns the result into
    a status. RUNNING while the job runs; a job that raises ValueError or RuntimeError fails with
    ``error_code``."""

    error_code: str = keys.PLAN_FAILED

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._job: Any = None

    def start(self) -> Any:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def finish(self, result: Any) -> Status:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def initialise(self) -> None:
        self._job = self.services.jobs.submit(self.start())

    def update(self) -> Status:
        if not self._job.done():
            return Status.RUNNING
        try:
            result = self._job.result()
        except (ValueError, RuntimeError) as e:
            return self.fail(self.error_code, str(e))
        return self.finish(result)

    def terminate(self, new_status: Status) -> None:
        """Preempted while the job runs (RUNNING -> INVALID): cancel it if it has not started and drop it, so that
        its result is never taken for the next start's."""
        if new_status == Status.INVALID and self.status == Status.RUNNING and self._job is not None:
            self._job.cancel()
        if new_status == Status.INVALID:
            self._job = None

    def accept_plan(self, res: Any, what: str, engaged_after: Any, message: str) -> Status:
        """A successful plan: note where it leaves the shears, store it in PLAN, log it."""
        res.info["engaged_after"] = engaged_after
        self.bb.set(keys.PLAN, res)
        self.emit_plan(res, what)
        return self.ok(message)

    def planner(self) -> Any:
        from planning.tasks import MotionPlanner

        sv = self.services
        planner = MotionPlanner(sv.robot, sv.scene.world(), sv.planning)
        return planner if sv.planner_wrap is None else sv.planner_wrap(planner)
