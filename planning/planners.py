"""Planners behind one interface, and the combinators that compose them (MoveIt Task Constructor style).

- ``CartesianPlanner``: a straight line in task space with orientation interpolation, IK at each step,
  a joint-jump threshold, collision checks; reports the fraction achieved.
- ``JointInterpolationPlanner``: a straight line in joint space, collision-checked at a resolution.
- ``SamplingPlanner``: OMPL RRTConnect in joint space with an fcl validity checker, path simplification
  and a time budget.
- ``fallbacks([...])`` tries planners in order; ``alternatives([...])`` plans with all and keeps the
  lowest cost (end-effector path length by default, or duration, or clearance).

Every planner returns a ``PlanResult``: a toppra-timed trajectory, or a failure reason. Ordinary
failures never raise; malformed inputs (NaN, wrong shapes) raise ValueError.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import pinocchio as pin

from core.frames import SHEARS_TCP
from planning.collision import CollisionWorld
from planning.config import PlanningConfig
from planning.ik import IKSolver, check_pose
from planning.robot_model import RobotModel
from planning.timing import SlowZone, toppra_trajectory
from planning.types import FailureReason, PlanResult
from planning.validate import densify


@dataclass
class Goal:
    """A joint goal ``q``, or a pose goal ``T`` (base_link) of ``frame``."""

    q: np.ndarray | None = None
    T: np.ndarray | None = None
    frame: str = SHEARS_TCP
    axis_only: bool = False  # pose goals: position and the frame's z axis; roll about z is free

    def __post_init__(self) -> None:
        if (self.q is None) == (self.T is None):
            raise ValueError("goal: give exactly one of q (joint goal) or T (pose goal)")
        if self.T is not None:
            self.T = check_pose(self.T, "goal.T")


@dataclass
class PlanContext:
    robot: RobotModel
    world: CollisionWorld
    cfg: PlanningConfig = field(default_factory=PlanningConfig)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    velocity_scale: float = 1.0
    time_results: bool = True  # False: planners return paths only (a task times the joined path once)
    _ik: dict[str, IKSolver] = field(default_factory=dict)

    def ik(self, frame: str = SHEARS_TCP) -> IKSolver:
        if frame not in self._ik:
            self._ik[frame] = IKSolver(self.robot, self.cfg.ik, frame)
        return self._ik[frame]

    def slow_zone(self) -> SlowZone | None:
        """Where the blade centre must move at the engagement speed: within the touch rule's engage radius of the cuts
        the jaws may touch (the world's allowed points; ``robot.shears.touch``). None in strict mode (no touch) or away
        from any cut."""
        touch = self.robot.config.shears.touch
        if touch.strict or not len(self.world.allowed_points):
            return None
        return SlowZone(self.world.allowed_points.copy(), touch.engage_radius_m,
                        touch.engage_speed_m_s * self.cfg.tasks.engage_speed_fraction)

    def time_path(self, path: np.ndarray, force: bool = False) -> PlanResult:
        """Time a path with toppra (unless ``time_results`` is off); a LIMITS failure when it cannot."""
        path = np.asarray(path)
        if not (self.time_results or force):
            return PlanResult(path=path, info={"path": path})
        try:
            return PlanResult(trajectory=toppra_trajectory(self.robot, path, velocity_scale=self.velocity_scale,
                                                           slow=self.slow_zone()),
                              path=path, info={"path": path})
        except (RuntimeError, ValueError) as e:  # toppra infeasible
            return PlanResult(reason=FailureReason.LIMITS, message=f"timing failed: {e}")


def _fail(planner: str, reason: FailureReason, message: str, **info) -> PlanResult:
    return PlanResult(reason=reason, message=message, planner=planner, info=info)


class Planner(ABC):
    name: str = "planner"

    @abstractmethod
    def plan(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> PlanResult: ...

    def _goal_q(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> tuple[np.ndarray | None, PlanResult | None]:
        """The joint goal: given, or a collision-free IK solution near the start."""
        if goal.q is not None:
            q = ctx.robot.check_q(goal.q, "goal.q")
            if not ctx.robot.within_limits(q):
                return None, _fail(self.name, FailureReason.LIMITS, "goal outside the joint limits")
            if ctx.world.in_collision(q):
                return None, _fail(self.name, FailureReason.COLLISION, "goal configuration in collision")
            return q, None
        assert goal.T is not None
        ik = ctx.ik(goal.frame)
        any_ik: list[np.ndarray] = []

        def accept(q: np.ndarray) -> bool:  # records every IK solution, accepts the collision-free ones
            any_ik.append(q)
            return ctx.world.is_valid(q)

        sols = ik.solve(goal.T, q_start, rng=ctx.rng, axis_only=goal.axis_only, accept=accept)
        if sols:
            return sols[0], None
        if any_ik:
            return None, _fail(self.name, FailureReason.COLLISION, "every IK solution of the goal collides")
        return None, _fail(self.name, FailureReason.IK, "no IK solution for the goal pose")


class JointInterpolationPlanner(Planner):
    name = "joint"

    def plan(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> PlanResult:
        q_start = ctx.robot.check_q(q_start, "q_start")
        q_goal, err = self._goal_q(ctx, q_start, goal)
        if err is not None:
            return err
        assert q_goal is not None  # _goal_q gives a q or a failure
        conflict = ctx.world.segment_conflict(q_start, q_goal, ctx.cfg.planners.joint_resolution_rad)
        if conflict is not None:
            return _fail(self.name, FailureReason.COLLISION, f"the straight joint-space line collides ({conflict})")
        res = ctx.time_path(np.array([q_start, q_goal]))
        res.planner = self.name
        return res


class CartesianPlanner(Planner):
    name = "cartesian"

    def plan(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> PlanResult:
        q_start = ctx.robot.check_q(q_start, "q_start")
        c = ctx.cfg.planners
        T0 = ctx.robot.fk(q_start, goal.frame)
        T1 = goal.T if goal.T is not None else ctx.robot.fk(ctx.robot.check_q(cast(np.ndarray, goal.q), "goal.q"), goal.frame)
        dp = T1[:3, 3] - T0[:3, 3]
        if goal.axis_only:  # rotate the z axis onto the goal's; roll about it is free
            z0, z1 = T0[:3, 2], T1[:3, 2]
            axis = np.cross(z0, z1)
            ang = float(np.arctan2(np.linalg.norm(axis), z0 @ z1))
            dw = axis / np.linalg.norm(axis) * ang if np.linalg.norm(axis) > 1e-12 else np.zeros(3)
        else:
            dw = pin.log3(T1[:3, :3] @ T0[:3, :3].T)
        n = max(1, int(np.ceil(max(np.linalg.norm(dp) / c.cartesian_step_m,
                                   np.linalg.norm(dw) / np.radians(c.cartesian_step_deg)))))
        ik = ctx.ik(goal.frame)
        q = q_start
        path = [q_start]
        for k in range(1, n + 1):
            s = k / n
            Tk = np.eye(4)
            Tk[:3, :3] = pin.exp3(s * dw) @ T0[:3, :3]
            Tk[:3, 3] = T0[:3, 3] + s * dp
            r = ik.solve_from(Tk, q, axis_only=goal.axis_only)
            frac = (k - 1) / n
            if not r.ok:
                return _fail(self.name, FailureReason.CARTESIAN_INCOMPLETE, f"IK failed at {frac:.0%} of the line",
                             fraction=frac)
            assert r.q is not None  # r.ok
            if np.max(np.abs(r.q - q)) > c.jump_threshold_rad:
                return _fail(self.name, FailureReason.CARTESIAN_INCOMPLETE,
                             f"joint jump of {np.max(np.abs(r.q - q)):.2f} rad at {frac:.0%} of the line", fraction=frac)
            conflict = ctx.world.segment_conflict(q, r.q, c.joint_resolution_rad)
            if conflict is not None:
                return _fail(self.name, FailureReason.COLLISION, f"collision at {frac:.0%} of the line ({conflict})",
                             fraction=frac)
            path.append(r.q)
            q = r.q
        if goal.q is not None and np.max(np.abs(q - goal.q)) > 1e-2:
            path.append(np.asarray(goal.q, float))  # same pose, the requested configuration
            conflict = ctx.world.segment_conflict(q, path[-1], c.joint_resolution_rad)
            if conflict is not None:
                return _fail(self.name, FailureReason.COLLISION, f"collision reaching the goal configuration ({conflict})",
                             fraction=1.0)
        res = ctx.time_path(np.array(path))
        res.planner = self.name
        res.info["fraction"] = 1.0
        return res


class SamplingPlanner(Planner):
    name = "sampling"

    def plan(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> PlanResult:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_NONE)
        # OMPL draws from one process-wide generator: seed it from the planner's own for every call, so that
        # the same problem gets the same path (and a seeded mission is reproducible)
        ou.RNG.setSeed(int(ctx.rng.integers(1, 2**31 - 1)))
        q_start = ctx.robot.check_q(q_start, "q_start")
        if not ctx.world.is_valid(q_start):
            return _fail(self.name, FailureReason.COLLISION, "start configuration in collision")
        q_goal, err = self._goal_q(ctx, q_start, goal)
        if err is not None:
            return err
        assert q_goal is not None  # _goal_q gives a q or a failure
        c = ctx.cfg.planners
        space = ob.RealVectorStateSpace(7)
        bounds = ob.RealVectorBounds(7)
        for j in range(7):
            bounds.setLow(j, float(ctx.robot.lower[j]))
            bounds.setHigh(j, float(ctx.robot.upper[j]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        world = ctx.world

        class Validity(ob.StateValidityChecker):
            def isValid(self, s) -> bool:  # noqa: N802 - OMPL's name
                return world.is_valid(np.array([s[i] for i in range(7)]))

        checker = Validity(si)
        si.setStateValidityChecker(checker)
        si.setStateValidityCheckingResolution(c.joint_resolution_rad / space.getMaximumExtent())
        si.setup()
        start, goal_s = space.allocState(), space.allocState()
        for j in range(7):
            start[j] = float(q_start[j])
            goal_s[j] = float(q_goal[j])
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(start, goal_s)
        planner = og.RRTConnect(si)
        planner.setRange(c.sampling_range_rad)
        planner.setProblemDefinition(pdef)
        planner.setup()
        t0 = time.perf_counter()
        iterations = [0]

        def stop() -> bool:  # an iteration budget (deterministic), capped by wall time
            iterations[0] += 1
            return iterations[0] > c.sampling_iterations or time.perf_counter() - t0 > c.sampling_time_s

        solved = planner.solve(ob.PlannerTerminationCondition(stop))
        if not solved or not pdef.hasExactSolution():
            return _fail(self.name, FailureReason.TIMEOUT,
                         f"no path within {c.sampling_iterations} iterations ({time.perf_counter() - t0:.2f} s)",
                         elapsed_s=time.perf_counter() - t0, iterations=iterations[0])
        path = pdef.getSolutionPath()
        og.PathSimplifier(si).simplifyMax(path)
        pts = np.array([[path.getState(i)[j] for j in range(7)] for i in range(path.getStateCount())])
        pts[0], pts[-1] = q_start, q_goal
        res = ctx.time_path(_densify_corners(pts, 0.05))
        res.planner = self.name
        res.info["elapsed_s"] = time.perf_counter() - t0
        res.info["iterations"] = iterations[0]
        return res


def _densify_corners(pts: np.ndarray, step: float) -> np.ndarray:
    """Waypoints every ``step`` rad so the timing spline follows the piecewise-linear path closely."""
    out = [pts[0]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return np.array(out)


# ---------------------------------------------------------------------------------------------- costs
def path_length_cost(ctx: PlanContext, res: PlanResult, frame: str = SHEARS_TCP) -> float:
    """Length (m) of the path the shears' blade centre travels."""
    q = res.trajectory.q if res.trajectory is not None else densify(cast(np.ndarray, res.path), 0.05)
    idx = np.linspace(0, len(q) - 1, min(len(q), 60)).astype(int)
    p = np.array([ctx.robot.fk(q[i], frame)[:3, 3] for i in idx])
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def duration_cost(ctx: PlanContext, res: PlanResult) -> float:
    if res.trajectory is None:
        res.trajectory = ctx.time_path(cast(np.ndarray, res.path), force=True).trajectory
    return float(res.trajectory.duration) if res.trajectory is not None else float("inf")


def clearance_cost(ctx: PlanContext, res: PlanResult) -> float:
    """Negative of the smallest clearance (m) along the trajectory: more room is cheaper."""
    q = res.trajectory.q if res.trajectory is not None else densify(cast(np.ndarray, res.path), 0.05)
    idx = np.linspace(0, len(q) - 1, min(len(q), 25)).astype(int)
    return -min(ctx.world.clearance(q[i]) for i in idx)


COSTS: dict[str, Callable[[PlanContext, PlanResult], float]] = {
    "path_length": path_length_cost,
    "duration": duration_cost,
    "clearance": clearance_cost,
}


# ---------------------------------------------------------------------------------------------- combinators
_REASON_ORDER = [FailureReason.LIMITS, FailureReason.CARTESIAN_INCOMPLETE, FailureReason.TIMEOUT,
                 FailureReason.COLLISION, FailureReason.IK]


def _most_telling(failures: list[PlanResult]) -> PlanResult:
    """The failure that got furthest: limits beat incomplete beat timeout beat collision beat ik."""
    return min(failures, key=lambda r: _REASON_ORDER.index(r.reason) if r.reason in _REASON_ORDER else 99)


class Fallbacks(Planner):
    """Try planners in order; the first success wins."""

    def __init__(self, planners: list[Planner]) -> None:
        if not planners:
            raise ValueError("fallbacks: needs at least one planner")
        self.planners = planners
        self.name = "fallbacks(" + ",".join(p.name for p in planners) + ")"

    def plan(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> PlanResult:
        failures: list[PlanResult] = []
        for p in self.planners:
            r = p.plan(ctx, q_start, goal)
            if r.ok:
                r.info["tried"] = [f.planner for f in failures] + [p.name]
                return r
            failures.append(r)
        out = _most_telling(failures)
        out.info["failures"] = {f.planner: f"{cast(FailureReason, f.reason).value}: {f.message}" for f in failures}
        return out


class Alternatives(Planner):
    """Plan with every planner and keep the lowest cost."""

    def __init__(self, planners: list[Planner], cost: str = "path_length") -> None:
        if not planners:
            raise ValueError("alternatives: needs at least one planner")
        if cost not in COSTS:
            raise ValueError(f"alternatives: unknown cost {cost!r}; known: {', '.join(COSTS)}")
        self.planners = planners
        self.cost = cost
        self.name = "alternatives(" + ",".join(p.name for p in planners) + ")"

    def plan(self, ctx: PlanContext, q_start: np.ndarray, goal: Goal) -> PlanResult:
        results = [p.plan(ctx, q_start, goal) for p in self.planners]
        ok = [r for r in results if r.ok]
        if not ok:
            out = _most_telling(results)
            out.info["failures"] = {r.planner: f"{cast(FailureReason, r.reason).value}: {r.message}" for r in results}
            return out
        for r in ok:
            r.cost = COSTS[self.cost](ctx, r)
        best = min(ok, key=lambda r: r.cost)
        best.info["costs"] = {r.planner: r.cost for r in ok}
        return best


def fallbacks(planners: list[Planner]) -> Fallbacks:
    return Fallbacks(planners)


def alternatives(planners: list[Planner], cost: str = "path_length") -> Alternatives:
    return Alternatives(planners, cost)
