"""The simulated-world run that ``vineprune mission`` performs until the mission tree lands.

It exercises the whole fake end to end: the arm deploys from fold to the detect pose under the referee,
the wrist camera captures the vine, the truth of every region is reported, and the arm folds again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from hardware.interfaces import CameraError, HardwareError, MotionStatus
from planning.timing import ptp_trajectory
from sim_hw.export import save_depth_mm, save_ids, save_rgb, vine_to_json
from sim_hw.sim import SimRobot, truth_params
from trees.config import Config
from trees.report import EventLog


@dataclass
class WorldRunResult:
    outcome: str  # completed / failed
    reason: str
    robot_time_s: float
    compute_time_s: float
    regions: list[dict]
    referee: dict


def _move(sim: SimRobot, log: EventLog, target: str, tick_s: float = 0.05, timeout_s: float = 60.0) -> str | None:
    arm = sim.arm
    traj = ptp_trajectory(sim.robot, arm.q, sim.robot.named(target))
    motion = arm.execute(traj)
    log.emit("motion_start", sim.clock.now(), target=target, duration_s=traj.duration)
    t_end = sim.clock.now() + traj.duration + timeout_s
    while not motion.status().done and sim.clock.now() < t_end:
        sim.clock.advance(tick_s)
    log.emit("motion_end", sim.clock.now(), target=target, status=motion.status().value, error=motion.error)
    if motion.status() != MotionStatus.SUCCEEDED:
        return f"move to {target} {motion.status().value}: {motion.error or 'timeout'}"
    return None


def run_world(config: Config, sim: SimRobot, report_dir: str | Path | None) -> WorldRunResult:
    t0 = time.perf_counter()
    log = EventLog(report_dir)
    regions = [r.to_json() for r in sim.vine.region_truth(truth_params(config.sim))]
    log.emit("mission_start", sim.clock.now(), vine=sim.vine.name, regions=len(regions),
             faults=[s.text for s in sim.faults.specs])
    log.write_json("truth.json", vine_to_json(sim.vine, sim.vine.region_truth(truth_params(config.sim))))
    reason = ""
    try:
        err = _move(sim, log, "detect")
        if err is None:
            try:
                frame = sim.camera.capture()
                log.emit("frame", sim.clock.now(), pose="detect",
                         visible_organs=int(len(set(frame.extras["instance_ids"].ravel().tolist()) - {0})))
                if log.directory is not None:
                    save_rgb(log.directory / "detect_rgb.png", frame.rgb)
                    save_depth_mm(log.directory / "detect_depth.png", frame.depth_m)
                    save_ids(log.directory / "detect_instances.png", frame.extras["instance_ids"])
            except CameraError as e:
                log.emit("frame_failed", sim.clock.now(), error=str(e))
            err = _move(sim, log, "fold")
        reason = err or ""
    except HardwareError as e:
        reason = str(e)
    outcome = "failed" if reason else "completed"
    referee = sim.report()
    result = WorldRunResult(outcome, reason, sim.clock.now(), time.perf_counter() - t0, regions, referee)
    summary = {
        "outcome": outcome,
        "reason": reason,
        "stage": "simulated world only (the pruning mission tree is not built yet)",
        "vine": sim.vine.name,
        "robot_time_s": round(result.robot_time_s, 3),
        "compute_time_s": round(result.compute_time_s, 3),
        "regions": regions,
        "collisions": len(referee["collisions"]),
        "limit_violations": len(referee["limit_violations"]),
        "referee": referee,
    }
    log.emit("mission_end", sim.clock.now(), outcome=outcome, reason=reason)
    log.write_json("summary.json", summary)
    log.close()
    return result
