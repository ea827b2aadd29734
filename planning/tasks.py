"""The four pruning tasks of thesis chapter 6: plan to scan, plan to cut, plan back, plan to cut sequential.

Each returns a ``PlanResult`` whose trajectory is validated (limits, continuity, collisions at fine
resolution) and starts at the given configuration. ``info["segments"]`` names the parts
(transit / approach / retreat / scan) with their start and end times. Ordinary failures return a
reason and never raise; non-finite inputs raise ValueError.

Task observers (for diagnosis: ``bench.diagnostics``): ``add_task_observer(observer)`` registers a callable that
every ``MotionPlanner`` calls after each of its tasks (``TASKS``) returns, as ``observer(task, planner, call,
result)``: the task's name, the planner, the call's arguments by parameter name (defaults filled in; ``self``
left out) and the ``PlanResult`` it returns. ``remove_task_observer`` takes it out again; ``observing_tasks`` does
both round a ``with`` block. Observers run in registration order, in the thread that planned, before the result
reaches the caller; they see the planner as the task left it and must not change the result. With none
registered a task costs a call and a check of an empty list more; nothing it computes depends on them. A task
that raises is not observed.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

import numpy as np

from core.cut import Cut
from core.frames import CAMERA_OPTICAL, SHEARS_TCP
from core.observers import Observers
from planning.collision import CollisionWorld
from planning.config import PlanningConfig
from planning.cut_poses import CutPose, back_off, iter_cut_pose_candidates, translate_along_tool
from planning.planners import (
    CartesianPlanner,
    Goal,
    JointInterpolationPlanner,
    PlanContext,
    SamplingPlanner,
    alternatives,
    fallbacks,
)
from planning.robot_model import RobotModel
from planning.types import FailureReason, PlanResult
from planning.validate import densify, validate_trajectory

WRIST_REACH_M = 0.75  # joint_2 axis to the joint_6 centre, arm stretched, plus a little

TASKS = ("plan_to_cut", "plan_to_cut_sequential", "plan_back", "plan_retreat", "plan_to_scan")
# observer(task name, planner, the call's arguments by name, the result); see the module docstring
TaskObserver = Callable[[str, "MotionPlanner", Mapping[str, Any], PlanResult], None]
# ``observer(task, planner, call, result)`` after every task of every ``MotionPlanner`` (module docstring)
_task_observers: Observers[TaskObserver] = Observers()
add_task_observer = _task_observers.add
remove_task_observer = _task_observers.remove
observing_tasks = _task_observers.observing


_Task = TypeVar("_Task", bound=Callable[..., PlanResult])


def _observed(task: _Task) -> _Task:
    """The task, its result handed to the registered observers (``add_task_observer``) on its way out."""
    name = task.__name__
    signature = inspect.signature(task)

    @functools.wraps(task)
    def run(self: MotionPlanner, *args: Any, **kwargs: Any) -> PlanResult:
        result = task(self, *args, **kwargs)
        if _task_observers:
            bound = signature.bind(self, *args, **kwargs)
            bound.apply_defaults()
            call = dict(bound.arguments)
            del call["self"]
            _task_observers.notify(name, self, call, result)
        return result

    return cast(_Task, run)


@dataclass
class _Segment:
    name: str
    result: PlanResult


@dataclass
class TaskStats:
    ik_candidates: int = 0
    valid_cut_poses: int = 0
    planners: list[str] = field(default_factory=list)


def _fail(reason: FailureReason | None, message: str, **info) -> PlanResult:
    return PlanResult(reason=reason, message=message, planner="task", info=info)


class MotionPlanner:
    """Plans the pruning tasks for one robot in one collision world."""

    def __init__(self, robot: RobotModel, world: CollisionWorld, cfg: PlanningConfig | None = None,
                 rng: np.random.Generator | None = None, into_row: np.ndarray | None = None) -> None:
        self.robot = robot
        self.world = world
        self.cfg = cfg or PlanningConfig()
        self.ctx = PlanContext(robot, world, self.cfg, rng or np.random.default_rng(0),
                               velocity_scale=self.cfg.tasks.velocity_scale, time_results=False)
        self.into_row = np.array([1.0, 0.0, 0.0]) if into_row is None else np.asarray(into_row, float)
        self._allowed_extra: list[np.ndarray] = []  # besides the cut point, where the jaws may touch (a cut they are on)
        # the reach check before IK: the shoulder (joint_2's axis) and how far the blade centre lies ahead of the wrist
        self._shoulder = robot.joint_origin("joint_2")
        self._tcp_ahead_of_wrist = robot.tool_axis_offset("joint_6")
        self.cartesian = CartesianPlanner()
        self.joint = JointInterpolationPlanner()
        self.sampling = SamplingPlanner()
        self.approach_planner = fallbacks([self.cartesian, self.joint])
        self.transit_planner = fallbacks([self.joint, self.sampling])

    # ------------------------------------------------------------------ helpers
    def _finish(self, q_start: np.ndarray, segments: list[_Segment], **info) -> PlanResult:
        """Join the segments' paths into one path, time it once with toppra (no stop between segments: the
        spline rounds the junction and toppra slows down there), and validate it."""
        parts: list[np.ndarray] = []
        bounds: list[int] = []
        n = 0
        for s in segments:
            p = densify(np.asarray(s.result.path), 0.05)
            p = p if not parts else p[1:]
            parts.append(p)
            n += len(p)
            bounds.append(n - 1)
        path = np.vstack(parts)
        timed = self.ctx.time_path(path, force=True)
        if not timed.ok:
            return _fail(timed.reason, timed.message)
        traj = timed.trajectory
        assert traj is not None  # time_path(force=True) succeeds with a trajectory
        report = validate_trajectory(self.robot, traj, q_start, self.world, self.cfg.planners.validate_resolution_rad)
        if not report.ok:
            return _fail(report.reason, f"validator: {report.message}", contacts=report.contacts)
        # Segment times: when the trajectory passes each segment's last waypoint.
        times, t_prev = [], 0.0
        for s, b in zip(segments, bounds, strict=True):
            d = np.max(np.abs(traj.q - path[b]), axis=1)
            t_end = float(traj.t[int(np.argmin(np.where(traj.t >= t_prev, d, np.inf)))])
            times.append((s.name, s.result.planner, round(t_prev, 4), round(t_end, 4)))
            t_prev = t_end
        return PlanResult(trajectory=traj, planner="+".join(s.result.planner for s in segments),
                          info={"segments": times, "path": path, "validated_configurations": report.checked_configurations,
                                **info})

    def _allow(self, point: np.ndarray) -> None:
        """Let the jaws touch the vine around this cut point (and the cut they are on, if any), nowhere else."""
        self.world.set_allowed(np.vstack([np.reshape(np.asarray(point, float), (1, 3)), *self._allowed_extra]))

    def _reachable(self, T_tcp: np.ndarray) -> bool:
        wrist = T_tcp[:3, 3] - self._tcp_ahead_of_wrist * T_tcp[:3, 2]
        return bool(np.linalg.norm(wrist - self._shoulder) <= WRIST_REACH_M)

    def reachable(self, T_tcp: np.ndarray) -> bool:
        """The reach check the cut-pose search makes before IK: whether the wrist (``joint_6``'s centre) of a blade
        centre pose ``T_tcp`` (base_link) lies within ``WRIST_REACH_M`` of the shoulder (``joint_2``'s axis)."""
        return self._reachable(T_tcp)

    def iter_cut_poses(self, q_start: np.ndarray, target: Cut, max_candidates: int = 150,
                       seeds: int = 3, stats: dict | None = None):
        """Collision-free, reachable cut poses with their IK solution, best first (a generator: the caller
        stops as soon as one leads to a plan): those at the pruning point, then at each slide offset in the
        target's window (``CutPose.slide_m``), ``max_candidates`` reachable candidates each. A candidate whose tool
        alone is in collision (``CollisionWorld.tool_surely_collides``, within the IK's tolerances) is dropped before
        IK. ``stats`` counts candidates with any IK solution (``ik``) and those dropped so (``blocked``)."""
        q_start = self.robot.check_q(q_start, "q_start")
        ik = self.ctx.ik(SHEARS_TCP)
        near: np.ndarray | None = None  # the last IK solution, valid or not: neighbouring candidates are close
        stats = stats if stats is not None else {}
        stats.setdefault("ik", 0)
        stats.setdefault("blocked", 0)
        slack_p, slack_o = ik.cfg.position_tolerance_m, math.radians(ik.cfg.orientation_tolerance_deg)
        for offset, point in target.points(self.cfg.tasks.cut_slide_m):
            self._allow(point)
            tried = 0
            for cand in iter_cut_pose_candidates(point, target.axis, self.into_row, self.cfg.tasks):
                if tried >= max_candidates:
                    break
                if not self._reachable(cand.T):
                    continue
                tried += 1
                if self.world.tool_surely_collides(cand.T, slack_p, slack_o):
                    stats["blocked"] += 1  # the shears in the wood at this pose, whatever the arm does
                    continue
                hit: list[np.ndarray] = []

                def accept(q: np.ndarray, hit: list[np.ndarray] = hit) -> bool:
                    hit.append(q)  # any IK solution, valid or not
                    return self.world.is_valid(q)

                extra = [near] if near is not None else []
                sols = ik.solve(cand.T, q_start, rng=self.ctx.rng, extra_seeds=extra, seeds=seeds, accept=accept)
                if hit:
                    stats["ik"] += 1
                    near = hit[0]
                if sols:
                    cand.q = sols[0]
                    cand.slide_m = offset
                    yield cand

    def cut_poses(self, q_start: np.ndarray, target: Cut, limit: int | None = None,
                  max_candidates: int = 150, seeds: int = 3) -> tuple[list[CutPose], FailureReason | None]:
        """Up to ``limit`` collision-free cut poses, best first; or the reason there is none. The world's jaw
        allowance is as the caller left it afterwards."""
        limit = limit or self.cfg.tasks.max_cut_poses
        stats: dict = {}
        found = []
        before = self.world.allowed_points.copy()
        try:
            for pose in self.iter_cut_poses(q_start, target, max_candidates, seeds, stats):
                found.append(pose)
                if len(found) >= limit:
                    break
        finally:
            self.world.set_allowed(before if len(before) else None)
        if found:
            return found, None
        return [], FailureReason.COLLISION if stats.get("ik") or stats.get("blocked") else FailureReason.IK

    def _retreats(self, q_start: np.ndarray):
        """Back-offs from where the arm stands, Cartesian first, joint interpolation as fallback: along the tool axis,
        one per approach distance (5-15 cm), then tilted off the axis towards each of the tool's sides
        (``tasks.retreat_tilts_deg``, at the first distance), which a caller reaches only when no straight one served
        it (none planned, or the plans after them failed). Yields (segment, None) for each that plans, then (None, the
        first failure) when none could be planned."""
        T = self.robot.fk(q_start, SHEARS_TCP)
        dists = self.cfg.tasks.approach_distances_m
        tried = [(d, 0.0, 0) for d in dists]
        tilted = [(dists[0], t, side) for t in self.cfg.tasks.retreat_tilts_deg for side in range(4)] if dists else []
        failures: list[PlanResult] = []
        planned = False
        for d, tilt, side in tried + tilted:
            r = self.approach_planner.plan(self.ctx, q_start, Goal(T=back_off(T, d, tilt, side)))
            if r.ok:
                planned = True
                yield _Segment("retreat", r), None
            else:
                failures.append(r)
        if not planned and failures:
            yield None, failures[0]

    def _retreat(self, q_start: np.ndarray) -> tuple[_Segment | None, PlanResult | None]:
        """The first back-off that can be planned (see ``_retreats``)."""
        return next(self._retreats(q_start))

    def _timed_retreat(self, q_start: np.ndarray) -> PlanResult:
        """The first back-off (``_retreats``) whose timed trajectory passes the validator, as a plan; else the first
        failure (a back-off that plans but whose trajectory fails, when every one that planned did)."""
        res: PlanResult | None = None
        for seg, err in self._retreats(q_start):
            if err is not None:
                return _fail(err.reason, f"retreat: {err.message}")
            assert seg is not None  # _retreats: a segment or a failure
            timed = self._finish(q_start, [seg])
            if timed.ok:
                return timed
            res = res or timed
        assert res is not None  # _retreats yields at least once
        return res

    def _approach_from(self, q_from: np.ndarray, poses: list[CutPose], with_sampling: bool) -> tuple[
            list[_Segment] | None, PlanResult | None, CutPose | None]:
        ik = self.ctx.ik(SHEARS_TCP)
        transit = self.transit_planner if with_sampling else self.joint
        try:
            return self._approach_poses(q_from, poses, ik, transit)
        finally:
            self.world.exempt_end(None)

    def _approach_poses(self, q_from: np.ndarray, poses: list[CutPose], ik, transit) -> tuple[
            list[_Segment] | None, PlanResult | None, CutPose | None]:
        """For each pose in turn: an approach pose 5-15 cm back along the tool axis, the engagement onto the cut and
        the transit to the approach pose; the first that plans, or the last failure."""
        last: PlanResult | None = None
        for pose in poses:
            self._allow(pose.T[:3, 3])
            self.world.exempt_end(pose.q)  # the jaws slide onto what they may touch at the cut
            for d in self.cfg.tasks.approach_distances_m:
                T_app = translate_along_tool(pose.T, -d)
                r = ik.solve_from(T_app, pose.q)
                q_app = r.q if r.ok and self.world.is_valid(r.q) else None
                if q_app is None:
                    sols = ik.solve(T_app, pose.q, rng=self.ctx.rng, seeds=2, accept=self.world.is_valid)
                    q_app = sols[0] if sols else None
                if q_app is None:
                    last = last or _fail(FailureReason.IK, "no collision-free approach pose")
                    continue
                engage = self.approach_planner.plan(self.ctx, q_app, Goal(T=pose.T))
                if not engage.ok:
                    last = engage
                    continue
                move = transit.plan(self.ctx, q_from, Goal(q=q_app))
                if not move.ok:
                    last = move
                    break  # another distance changes little for the transit: next pose
                return [_Segment("transit", move), _Segment("approach", engage)], None, pose
        return None, last, None

    def _engage(self, q_from: np.ndarray, target: Cut, finish: Callable[[list[_Segment], CutPose, int], PlanResult],
                skip_poses: int = 0, sampling: bool = False) -> PlanResult:
        """Transit + approach to the best cut pose that leads to a plan: joint-interpolation transits for the
        ranked poses first (``sampling``: sampling transits from the start), then sampling for the two best;
        the first ``skip_poses`` valid poses are passed over. ``finish(segments, pose, rank)`` joins, times and
        validates a found plan; when the timed trajectory fails the validator (the spline strays from the
        checked path), the next pose is tried. Returns the first finished plan, or the most telling failure."""
        poses: list[CutPose] = []
        stats: dict = {}
        last: PlanResult | None = None
        skipped = 0

        def attempt(candidates: list[CutPose], with_sampling: bool) -> PlanResult | None:
            nonlocal last
            for pose in candidates:
                segs, fail, used = self._approach_from(q_from, [pose], with_sampling=with_sampling)
                if segs is None:
                    last = fail or last
                    continue
                assert used is not None  # _approach_from gives segments with their pose
                res = finish(segs, used, skip_poses + next(i for i, p in enumerate(poses) if p is used))
                if res.ok:
                    return res
                last = res
            return None

        for pose in self.iter_cut_poses(q_from, target, self.cfg.tasks.cut_pose_candidates, stats=stats):
            if skipped < skip_poses:
                skipped += 1
                continue
            poses.append(pose)
            done = attempt([pose], sampling)
            if done is not None:
                return done
            if len(poses) >= self.cfg.tasks.max_cut_poses:
                break
        if not poses:
            reason = FailureReason.COLLISION if stats.get("ik") or stats.get("blocked") else FailureReason.IK
            what = "IK solution" if reason == FailureReason.IK else "collision-free pose"
            return _fail(reason, f"no {what} for cut {target.designation}")
        if not sampling:
            done = attempt(poses[:2], True)
            if done is not None:
                return done
        assert last is not None
        if last.message.startswith(f"cut {target.designation}"):
            return last
        return _fail(last.reason, f"cut {target.designation}: {last.message}", **{k: v for k, v in last.info.items()
                                                                           if k == "contacts"})

    def _finish_cut(self, q_start: np.ndarray, segs: list[_Segment], pose: CutPose, rank: int) -> PlanResult:
        """Time and validate a plan that ends engaged on ``pose`` (the jaws may touch the vine around its own
        point); the info says which pose, where the blades close and how far the cut slid."""
        self._allow(pose.T[:3, 3])
        self.world.exempt_end(pose.q)
        try:
            res = self._finish(q_start, segs, cut_pose=pose.T, cut_pose_rank=rank, cut_point=pose.T[:3, 3].copy(),
                               cut_slide_m=pose.slide_m)
        finally:
            self.world.exempt_end(None)
        if res.ok:
            assert res.trajectory is not None  # _finish succeeds with a trajectory
            res.info["cut_q"] = res.trajectory.q[-1]
            # where the jaws were allowed to touch on the way in (this cut first, then a previous one they came from):
            # leaving the cut retraces that way, with the same allowance
            pts = np.vstack([pose.T[:3, 3][None, :], *self._allowed_extra])
            _, first = np.unique(pts.round(6), axis=0, return_index=True)
            res.info["engaged_points"] = pts[np.sort(first)]
            stuck = self._no_way_out(res.info["cut_q"], res.info["engaged_points"])
            if stuck is not None:
                return stuck
        return res

    def _no_way_out(self, q_cut: np.ndarray, engaged: np.ndarray) -> PlanResult | None:
        """Every later plan leaves a cut by backing off (``_retreats``: ``plan_back``, ``plan_retreat``,
        ``plan_to_cut_sequential``): a cut pose with no such retreat would hold the shears on the vine with no
        plan out, so it is refused here (None: a retreat plans; else the failure, for the next pose to be tried). The
        retreat must pass as ``plan_retreat`` would execute it: timed and through the validator, whose spline may
        stray from the checked path by the millimetre that drags a hook through the wood it lay against. The check runs
        with the allowance and exemptions a plan from the cut would have, then restores the plan's."""
        with self.world.allowance_kept():
            self.world.set_allowed(engaged)
            self.world.exempt_start(q_cut)
            self.world.exempt_end(None)
            out = self._timed_retreat(q_cut)
        return None if out.ok else _fail(out.reason, f"no retreat from the cut pose ({out.message})")

    # ------------------------------------------------------------------ tasks
    @_observed
    def plan_to_cut(self, q_start: np.ndarray, target: Cut, allowed_extra: list[np.ndarray] | None = None,
                    skip_poses: int = 0, sampling: bool = False) -> PlanResult:
        """Aim at the pruning point and engage the shears on it: transit to an approach pose 5-15 cm back
        along the tool axis (joint interpolation, then sampling), then a Cartesian approach (joint
        interpolation as fallback). A cut pose that cannot be left by backing off along the tool axis is passed
        over for the next (``_no_way_out``): every later plan starts with that retreat."""
        q_start = self.robot.check_q(q_start, "q_start")
        self._allowed_extra = [np.asarray(p, float).reshape(-1, 3) for p in allowed_extra or []]
        self.world.exempt_start(q_start)
        try:
            return self._engage(q_start, target, lambda segs, pose, rank: self._finish_cut(q_start, segs, pose, rank),
                                skip_poses, sampling)
        finally:
            self._allowed_extra = []
            self.world.set_allowed(None)
            self.world.exempt_start(None)

    @_observed
    def plan_back(self, q_start: np.ndarray, named: str = "detect", cut_point: np.ndarray | None = None,
                  goal: np.ndarray | None = None) -> PlanResult:
        """Retreat 5-15 cm along the tool axis when engaged on ``cut_point`` (a point, or the (k, 3) points the
        jaws were allowed to touch on the way in, the cut first: ``info["engaged_points"]`` of the cut's plan), then
        go to a named configuration (detect or fold), or to the joint configuration ``goal``. When the timed
        trajectory fails the validator (its spline strays from the checked path into the vine), a sampling transit
        is tried, then the next retreat distance: at most twice per distance."""
        q_start = self.robot.check_q(q_start, "q_start")
        q_goal = self.robot.named(named) if goal is None else self.robot.check_q(goal, "goal")
        self.world.set_allowed(None if cut_point is None else [cut_point])
        self.world.exempt_start(q_start)
        try:
            retreats = self._retreats(q_start) if cut_point is not None else iter([(None, None)])
            res: PlanResult | None = None
            for seg, err in retreats:
                if err is not None:
                    return _fail(err.reason, f"retreat: {err.message}")
                segs = [] if seg is None else [seg]
                q = q_start if seg is None else seg.result.path[-1]
                for transit in (self.transit_planner, self.sampling):
                    move = transit.plan(self.ctx, q, Goal(q=q_goal))
                    if not move.ok:
                        res = res or _fail(move.reason, f"to {named}: {move.message}", **move.info)
                        continue
                    timed = self._finish(q_start, [*segs, _Segment("transit", move)])
                    if timed.ok:
                        return timed
                    res = timed
            assert res is not None
            return res
        finally:
            self.world.set_allowed(None)
            self.world.exempt_start(None)

    @_observed
    def plan_retreat(self, q_start: np.ndarray, cut_point: np.ndarray | None = None) -> PlanResult:
        """Only back off 5-15 cm along the tool axis, or tilted off it when no straight back-off plans (``_retreats``;
        used to clear a jam or to leave the canopy safely): the first whose timed trajectory passes the validator;
        ``cut_point`` as for ``plan_back``."""
        q_start = self.robot.check_q(q_start, "q_start")
        self.world.set_allowed(None if cut_point is None else [cut_point])
        self.world.exempt_start(q_start)
        try:
            return self._timed_retreat(q_start)
        finally:
            self.world.set_allowed(None)
            self.world.exempt_start(None)

    @_observed
    def plan_to_cut_sequential(self, q_start: np.ndarray, current_point: np.ndarray, target: Cut,
                               skip_poses: int = 0, sampling: bool = False) -> PlanResult:
        """From an engaged cut: disengage (retreat along the tool axis), re-aim and re-engage the next cut,
        without going back to the detect pose; ``current_point`` as ``cut_point`` for ``plan_back``."""
        q_start = self.robot.check_q(q_start, "q_start")
        current_point = np.asarray(current_point, float).reshape(-1, 3)
        self._allowed_extra = [current_point]
        self.world.set_allowed(current_point)
        self.world.exempt_start(q_start)
        try:
            seg, err = self._retreat(q_start)
            if seg is None:
                assert err is not None  # _retreats: no segment, then the first failure
                return _fail(err.reason, f"disengage: {err.message}")
            q_ret = cast(np.ndarray, seg.result.path)[-1]

            def finish(segs: list[_Segment], pose: CutPose, rank: int) -> PlanResult:
                segs[0].name = "re-aim"
                return self._finish_cut(q_start, [seg, *segs], pose, rank)

            return self._engage(q_ret, target, finish, skip_poses, sampling)
        finally:
            self._allowed_extra = []
            self.world.set_allowed(None)
            self.world.exempt_start(None)

    def scan_poses(self, target: np.ndarray, yaw_deg: float | None = None, pitch_deg: float | None = None,
                   distance_m: float | None = None, pitch_offset_deg: float = 0.0) -> list[np.ndarray]:
        """Camera poses (T_base_camera) on the square pattern around the target: the corners
        (+yaw, +pitch), (-yaw, +pitch), (-yaw, -pitch), (+yaw, -pitch), back to the first; the camera
        orbits the target at the given distance, looking at it, image upright; ``pitch_offset_deg`` centres
        the square on a view from above (positive) instead of a level one."""
        t = self.cfg.tasks
        yaw = np.radians(t.scan_yaw_deg if yaw_deg is None else yaw_deg)
        pitch = np.radians(t.scan_pitch_deg if pitch_deg is None else pitch_deg)
        dist = t.scan_distance_m if distance_m is None else distance_m
        target = np.asarray(target, float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"scan target: expected 3 finite numbers, got {target!r}")
        fwd = self.into_row - np.array([0.0, 0.0, self.into_row[2]])
        fwd /= np.linalg.norm(fwd)
        off = np.radians(pitch_offset_deg)
        corners = [(yaw, off + pitch), (-yaw, off + pitch), (-yaw, off - pitch), (yaw, off - pitch), (yaw, off + pitch)]
        out = []
        for y, p in corners:
            d = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]]) @ fwd
            side = np.cross([0.0, 0.0, 1.0], d)
            side /= np.linalg.norm(side)
            c, s = np.cos(p), np.sin(p)
            z = c * d - s * np.array([0.0, 0.0, 1.0])  # pitch > 0 looks down from above
            x = np.cross(z, [0.0, 0.0, -1.0])
            x /= np.linalg.norm(x)
            yv = np.cross(z, x)
            T = np.eye(4)
            T[:3, :3] = np.column_stack([x, yv, z])
            T[:3, 3] = target - dist * z
            out.append(T)
        return out

    @_observed
    def plan_to_scan(self, q_start: np.ndarray, target: np.ndarray, yaw_deg: float | None = None,
                     pitch_deg: float | None = None, distance_m: float | None = None,
                     cut_point: np.ndarray | None = None) -> PlanResult:
        """Aim at the target and run the square pattern; ``info["capture_times"]`` are the trajectory times
        (s) where frames are captured and ``info["capture_poses"]`` the camera poses there. The camera's roll
        about its optical axis is left free; when the pattern cannot be planned level at the configured
        distance, it is tried 5 cm farther and closer, then centred on views from 20 and 40 deg above. When the
        shears are engaged on ``cut_point`` (a region retried after a failure there), the plan first retreats
        5-15 cm along the tool axis, as ``plan_back`` does: the jaws never sweep sideways out of the canopy."""
        q_start = self.robot.check_q(q_start, "q_start")
        base = self.cfg.tasks.scan_distance_m if distance_m is None else distance_m
        last: PlanResult | None = None
        self.world.set_allowed(None if cut_point is None else [np.asarray(cut_point, float)])
        self.world.exempt_start(q_start)
        try:
            pre: list[_Segment] = []
            q_from = q_start
            if cut_point is not None:
                seg, err = self._retreat(q_start)
                if seg is None:
                    assert err is not None  # _retreats: no segment, then the first failure
                    return _fail(err.reason, f"retreat: {err.message}")
                pre, q_from = [seg], cast(np.ndarray, seg.result.path)[-1]
            for offset in (0.0, 20.0, 40.0):
                for d in (base, base + 0.05, base - 0.05):
                    if d < 0.1:
                        continue
                    res = self._scan_at(q_start, target, yaw_deg, pitch_deg, d, offset, q_from=q_from, pre=pre)
                    if res.ok:
                        res.info["scan_distance_m"] = d
                        res.info["scan_pitch_offset_deg"] = offset
                        return res
                    last = last or res
        finally:
            self.world.set_allowed(None)
            self.world.exempt_start(None)
        assert last is not None
        return last

    def _camera_deviation(self, path: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        """Largest distance (m) of the camera along a joint path (its waypoints joined by straight joint-space
        segments, sampled every 0.02 rad) from the segment a-b."""
        qs = [np.asarray(path[0], float)]
        for qa, qb in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(np.ceil(np.max(np.abs(qb - qa)) / 0.02)))
            qs.extend(qa + (qb - qa) * (k / n) for k in range(1, n + 1))
        cams = np.array([self.robot.fk(q, CAMERA_OPTICAL)[:3, 3] for q in qs])
        ab = b - a
        t = np.clip(((cams - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        return float(np.max(np.linalg.norm(cams - (a + t[:, None] * ab), axis=1)))

    def _scan_at(self, q_start: np.ndarray, target: np.ndarray, yaw_deg: float | None, pitch_deg: float | None,
                 distance_m: float, pitch_offset_deg: float = 0.0, q_from: np.ndarray | None = None,
                 pre: list[_Segment] | None = None) -> PlanResult:
        """The scan at one distance and pitch offset, from ``q_from`` (default ``q_start``) after the segments
        ``pre`` (a retreat) that lead there from ``q_start``."""
        pre = pre or []
        q_from = q_start if q_from is None else q_from
        corners = self.scan_poses(target, yaw_deg, pitch_deg, distance_m, pitch_offset_deg)
        cam = CAMERA_OPTICAL
        ik = self.ctx.ik(cam)
        sols = ik.solve(corners[0], q_from, rng=self.ctx.rng, axis_only=True, accept=self.world.is_valid)
        if not sols:
            any_sol = ik.solve(corners[0], q_from, rng=self.ctx.rng, axis_only=True)
            return _fail(FailureReason.COLLISION if any_sol else FailureReason.IK, "no pose to start the scan")
        q0 = sols[0]
        transit = alternatives([self.joint, self.sampling], cost=self.cfg.cost).plan(self.ctx, q_from, Goal(q=q0))
        if not transit.ok:
            return _fail(transit.reason, f"to the scan start: {transit.message}")
        edge_planner = fallbacks([self.cartesian, self.joint])
        q = q0
        path = [q0]
        used: list[str] = []
        limit = self.cfg.tasks.scan_edge_deviation_m
        for T_from, T in zip(corners[:-1], corners[1:], strict=True):
            r = edge_planner.plan(self.ctx, q, Goal(T=T, frame=cam, axis_only=True))
            if not r.ok:
                return _fail(r.reason, f"scan edge: {r.message}")
            # A joint-interpolated edge to another IK branch can swing the camera far off the pattern (and the
            # frames along it would see nothing): such an edge fails this variant of the scan.
            r_path = cast(np.ndarray, r.path)  # a successful plan has its path
            off = self._camera_deviation(r_path, T_from[:3, 3], T[:3, 3])
            if off > limit:
                return _fail(FailureReason.IK, f"scan edge: the camera leaves the pattern by {off:.2f} m (> {limit:.2f})")
            path.extend(r_path[1:])
            q = r_path[-1]
            used.append(r.planner)
        scan = PlanResult(path=np.array(path), planner="cartesian" if set(used) == {"cartesian"} else "cartesian/joint")
        res = self._finish(q_start, [*pre, _Segment("transit", transit), _Segment("scan", scan)])
        if not res.ok:
            return res
        tr = res.trajectory
        assert tr is not None  # _finish succeeds with a trajectory
        t0 = res.info["segments"][len(pre) + 1][2]
        i0 = int(np.searchsorted(tr.t, t0))
        cams = np.array([self.robot.fk(qq, CAMERA_OPTICAL)[:3, 3] for qq in tr.q[i0:]])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(cams, axis=0), axis=1))])
        n = self.cfg.tasks.scan_views
        fr = (np.arange(n) + 0.5) / n * arc[-1] if arc[-1] > 0 else np.zeros(n)
        idx = i0 + np.searchsorted(arc, fr).clip(0, len(cams) - 1)
        res.info["capture_times"] = [float(tr.t[i]) for i in idx]
        res.info["capture_poses"] = [self.robot.fk(tr.q[i], CAMERA_OPTICAL) for i in idx]
        res.info["scan_start_time"] = t0
        return res
