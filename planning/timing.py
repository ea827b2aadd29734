"""Time parameterisation: toppra for planned paths, ruckig for jerk-limited point-to-point moves and stops."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

from planning.robot_model import RobotModel
from planning.types import JointTrajectory


def ptp_trajectory(robot: RobotModel, q0: np.ndarray, q1: np.ndarray, dt: float = 0.01,
                   velocity_scale: float = 1.0) -> JointTrajectory:
    """A time-synchronised, jerk-limited move from rest at q0 to rest at q1 (ruckig), sampled every dt."""
    q0 = robot.check_q(q0, "q0")
    q1 = robot.check_q(q1, "q1")
    if not robot.within_limits(q1):
        raise ValueError(f"q1: outside the joint limits: {np.round(q1, 4).tolist()}")
    if not 0 < velocity_scale <= 1:
        raise ValueError(f"velocity_scale: expected (0, 1], got {velocity_scale}")
    inp = InputParameter(7)
    inp.current_position = q0.tolist()
    inp.current_velocity = [0.0] * 7
    inp.current_acceleration = [0.0] * 7
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * 7
    inp.target_acceleration = [0.0] * 7
    inp.max_velocity = (robot.vmax * velocity_scale).tolist()
    inp.max_acceleration = robot.amax.tolist()
    inp.max_jerk = robot.jmax.tolist()
    inp.synchronization = Synchronization.Phase  # a straight line in joint space
    traj = Trajectory(7)
    result = Ruckig(7).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig could not time the move: {result}")
    duration = float(traj.duration)
    if duration <= 0.0:
        return JointTrajectory.hold(q1)
    n = max(2, int(np.ceil(duration / dt)) + 1)
    ts = np.linspace(0.0, duration, n)
    samples = [traj.at_time(float(t)) for t in ts]
    q = np.array([s[0] for s in samples])
    qd = np.array([s[1] for s in samples])
    qdd = np.array([s[2] for s in samples])
    q[0], qd[0], qdd[0] = q0, 0.0, 0.0
    q[-1], qd[-1], qdd[-1] = q1, 0.0, 0.0
    return JointTrajectory(ts, q, qd, qdd)


ZONE_LEAD_M = 0.01  # a slow zone's cap starts this much before it (m), more each time the samples show it too late
TOPPRA_MARGIN = 0.97  # toppra's constant-acceleration parametrisation may overshoot a limit by ~2 % off-grid


def sampled_extremes(traj: JointTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """Largest |velocity| and |acceleration| per joint on the samples and on the finite differences between
    them (the values a controller streaming the samples commands)."""
    v = np.abs(traj.qd).max(axis=0)
    a = np.abs(traj.qdd).max(axis=0)
    if traj.t.size > 1:
        dt = np.diff(traj.t)[:, None]
        v = np.maximum(v, (np.abs(np.diff(traj.q, axis=0)) / dt).max(axis=0))
        a = np.maximum(a, (np.abs(np.diff(traj.qd, axis=0)) / dt).max(axis=0))
    return v, a


@dataclass(frozen=True)
class SlowZone:
    """Where a path must go slowly: the blade centre moves no faster than ``speed_m_s`` while it lies within
    ``radius_m`` of one of ``points`` (base_link; the cuts being engaged: the shears' touch rule)."""

    points: np.ndarray
    radius_m: float
    speed_m_s: float


def _in_zone(robot: RobotModel, q: np.ndarray, points: np.ndarray, radius_m: float) -> bool:
    """Whether the blade centre at q lies within ``radius_m`` of one of ``points`` (base_link)."""
    from core.frames import SHEARS_TCP

    tcp = robot.fk(q, SHEARS_TCP)[:3, 3]
    return bool(len(points)) and float(np.min(np.linalg.norm(points - tcp, axis=1))) <= radius_m


def _zone_velocity_limit(robot: RobotModel, spline, zone: SlowZone, v: np.ndarray, margin: float, lead_m: float):
    """toppra's varying joint velocity limit for a slow zone: within ``lead_m`` more than its radius, each joint's limit
    is scaled so that the path speed stays under ``speed_m_s`` over the blade centre's speed per unit path parameter
    (the joints keep their ratio, only the path speed is capped). toppra bounds the speed at its grid points: the
    lead-in lets the path finish slowing down before it enters the zone."""
    pts = np.asarray(zone.points, float).reshape(-1, 3)

    def limits(s: float) -> np.ndarray:
        q = np.asarray(spline(s), float)
        lim = v.copy()
        if _in_zone(robot, q, pts, zone.radius_m + lead_m):
            dq = np.asarray(spline(s, 1), float)
            per_s = float(np.linalg.norm(robot.jacobian(q)[:3] @ dq))
            if per_s > 1e-12:
                lim = np.minimum(lim, np.maximum(np.abs(dq) * (zone.speed_m_s * margin / per_s), 1e-12))
        return np.column_stack([-lim, lim])

    return limits


def zone_speed(robot: RobotModel, traj: JointTrajectory, zone: SlowZone) -> float:
    """The blade centre's fastest sampled speed (m/s) inside the zone: |J(q) qd| at each sample whose blade centre
    lies in it, as the fake's referee measures it (0 when none does)."""
    pts = np.asarray(zone.points, float).reshape(-1, 3)
    inside = [float(np.linalg.norm(robot.jacobian(q)[:3] @ qd)) for q, qd in zip(traj.q, traj.qd, strict=True)
              if _in_zone(robot, q, pts, zone.radius_m)]
    return max(inside, default=0.0)


def toppra_trajectory(robot: RobotModel, path: np.ndarray, dt: float = 0.01, velocity_scale: float = 1.0,
                      margin: float = TOPPRA_MARGIN, check_samples: bool = True,
                      slow: SlowZone | None = None) -> JointTrajectory:
    """Time-optimal parameterisation (toppra) of a joint path (N, 7) under the velocity and acceleration
    limits, from rest to rest, sampled every dt.

    The path is a cubic spline through the waypoints, gridded where it bends (toppra's
    ``propose_gridpoints``). toppra enforces the limits at its grid points; the samples (and the finite
    differences between them, what a controller streaming at 1/dt sees) are then checked and the margin
    tightened until they hold. ``slow``: where the blade centre's speed is capped as well (near a cut).
    """
    import toppra

    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 7 or len(path) < 2:
        raise ValueError(f"path: expected (N >= 2, 7) joint waypoints, got {path.shape}")
    if not np.all(np.isfinite(path)):
        raise ValueError("path: contains non-finite values")
    keep = np.concatenate([[True], np.max(np.abs(np.diff(path, axis=0)), axis=1) > 1e-9])
    path = path[keep]
    if len(path) < 2:
        return JointTrajectory.hold(path[0])
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(seg)]) / float(np.sum(seg))
    if len(path) == 2:
        spline = toppra.SplineInterpolator(ss, path)
        grid = np.linspace(0.0, 1.0, 60)
    else:
        spline = toppra.SplineInterpolator(ss, path, bc_type="clamped")
        proposed = np.asarray(toppra.interpolator.propose_gridpoints(
            spline, max_err_threshold=1e-3, max_iteration=50, max_seg_length=0.02, min_nb_points=60))
        # Curvature concentrates between waypoints: keep every knot and the middle of every interval too.
        grid = np.unique(np.concatenate([proposed, ss, (ss[:-1] + ss[1:]) / 2.0]))
    vlim, alim = robot.vmax * velocity_scale, robot.amax
    zone_margin, lead = margin, ZONE_LEAD_M  # the blade centre's cap in the slow zone, tightened on its own
    for _ in range(5):
        v, a = vlim * margin, alim * margin
        velocity = (toppra.constraint.JointVelocityConstraint(np.column_stack([-v, v])) if slow is None else
                    toppra.constraint.JointVelocityConstraintVarying(
                        _zone_velocity_limit(robot, spline, slow, v, zone_margin, lead)))
        constraints = [
            velocity,
            toppra.constraint.JointAccelerationConstraint(np.column_stack([-a, a])),
        ]
        algo = toppra.algorithm.TOPPRA(constraints, spline, gridpoints=grid, parametrizer="ParametrizeConstAccel")
        traj = algo.compute_trajectory(0.0, 0.0)
        if traj is None:
            raise RuntimeError("toppra found no feasible parameterisation")
        duration = float(traj.duration)
        ts = np.arange(0.0, duration, dt)  # on the dt grid, so a controller ticking at dt meets every sample
        if duration - ts[-1] > 1e-6 or len(ts) < 2:
            ts = np.append(ts, duration)
        else:
            ts[-1] = duration
        q, qd, qdd = traj(ts), traj(ts, 1), traj(ts, 2)
        q[0], q[-1] = path[0], path[-1]
        qd[0] = qd[-1] = 0.0
        out = JointTrajectory(ts, q, qd, qdd)
        if not check_samples:
            break
        vs, as_ = sampled_extremes(out)
        ratio = max(float(np.max(vs / vlim)), float(np.max(as_ / alim)))
        zone_ratio = 0.0 if slow is None else zone_speed(robot, out, slow) / slow.speed_m_s
        if ratio <= 1.0 and zone_ratio <= 1.0:
            break
        if ratio > 1.0:
            margin *= 0.995 / ratio
        if zone_ratio > 1.0:
            zone_margin *= 0.995 / zone_ratio
            lead += ZONE_LEAD_M
    return out


def toppra_optimal_duration(robot: RobotModel, path: np.ndarray, slow: SlowZone | None = None) -> float:
    """The toppra optimum for the path at the full limits, the blade centre's cap in ``slow`` included (the reference
    for duration-over-optimal)."""
    return toppra_trajectory(robot, path, dt=0.01, margin=1.0, check_samples=False, slow=slow).duration


STOP_JERK_CAP = 100.0  # a stop's jerk at most this many times ``RobotModel.jmax`` (see ``stop_jerk``)


def stop_jerk(robot: RobotModel, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """The jerk (rad/s^3 per joint) a stop from velocity ``qd`` and acceleration ``qdd`` ramps the acceleration down
    with: ``robot.jmax``, but where a joint still accelerates towards its velocity limit, enough that its velocity
    stays within ``vmax`` while the acceleration goes to zero (it rises by qdd^2 / 2j meanwhile), up to
    ``STOP_JERK_CAP`` times ``jmax``. The arm's published limits are velocity and acceleration; the jerk limit is
    the project's own (``../shared/reference/gen3.md``), so it gives way. Without this, a stop from full
    acceleration near full speed peaks at 1.5 times the velocity limit."""
    qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
    headroom = np.maximum(robot.vmax - np.abs(qd), 1e-9)
    rising = qd * qdd > 0.0
    need = np.where(rising, qdd * qdd / (2.0 * headroom), 0.0)
    return np.minimum(np.maximum(robot.jmax, need), STOP_JERK_CAP * robot.jmax)


def ruckig_stop(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None) -> Trajectory:
    """Ruckig's time-optimal stop from (q, qd, qdd) to rest (velocity interface, the joints synchronised):
    acceleration within ``amax`` (``qdd`` is clipped to it), jerk ``stop_jerk``; the velocity stays within ``vmax``
    from any state within the limits but the few no jerk up to the cap can save (a joint at its velocity limit
    still accelerating hard). RuntimeError if ruckig finds none."""
    from ruckig import ControlInterface

    qd = np.asarray(qd, float)
    qdd = np.zeros(7) if qdd is None else np.clip(np.asarray(qdd, float), -robot.amax, robot.amax)
    inp = InputParameter(7)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position = np.asarray(q, float).tolist()
    inp.current_velocity = qd.tolist()
    inp.current_acceleration = qdd.tolist()
    inp.target_velocity = [0.0] * 7
    inp.target_acceleration = [0.0] * 7
    inp.max_velocity = (np.maximum(robot.vmax, np.abs(qd))).tolist()
    inp.max_acceleration = robot.amax.tolist()
    inp.max_jerk = stop_jerk(robot, qd, qdd).tolist()
    traj = Trajectory(7)
    result = Ruckig(7).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig could not compute a stop: {result}")
    return traj


def smooth_stop(robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None,
                dt: float = 0.01) -> JointTrajectory:
    """``ruckig_stop`` from any state, sampled every dt."""
    traj = ruckig_stop(robot, robot.check_q(q, "q"), qd, qdd)
    duration = max(float(traj.duration), dt)
    n = max(2, int(np.ceil(duration / dt)) + 1)
    ts = np.linspace(0.0, duration, n)
    s = [traj.at_time(float(t)) for t in ts]
    return JointTrajectory(ts, np.array([x[0] for x in s]), np.array([x[1] for x in s]), np.array([x[2] for x in s]))
