"""``vineprune bench ros``: command-to-motion latency and joint-state rate against the simulated nodes, and the
mission over DDS (real time and lockstep) beside the same mission in process."""

from __future__ import annotations

import statistics
import time
from typing import TYPE_CHECKING, cast

import numpy as np

from hardware.ros2.config import Ros2Config
from mission.config import Config
from mission.ros_mission import SimProcess, compare_missions, in_process_summary, pick_domain_id, run_mission_via_ros
from planning.robot_model import RobotModel

if TYPE_CHECKING:
    from hardware.ros2.arm import RosMotion


def bench_command_to_motion(ros_cfg: Ros2Config, config: Config, moves: int = 10) -> dict:
    """Command-to-motion latency against the simulated nodes (in a child process): for each of ``moves``
    point-to-point moves, the time from ``execute`` until the joint states show the arm past the first
    1e-4 rad of the commanded motion, less the time the command itself takes to get there."""
    from hardware.ros2.robot import connect
    from planning.timing import ptp_trajectory

    robot = RobotModel(config.robot)
    rr = connect(ros_cfg, robot, name="vineprune_bench")
    lat, hz = [], []
    try:
        rr.wait_ready(30.0)
        n0, t0 = rr.arm.joint_state_count, time.monotonic()
        time.sleep(1.0)
        hz.append((rr.arm.joint_state_count - n0) / (time.monotonic() - t0))
        targets = [robot.named("detect"), robot.named("fold")]
        for k in range(moves):
            q0 = rr.arm.joint_state().q
            tr = ptp_trajectory(robot, q0, targets[k % 2])
            m = cast("RosMotion", rr.arm.execute(tr))  # the simulated nodes: the ros2_control backend's motion
            while not m.status().done:
                time.sleep(0.01)
            if m.latency_s is not None:
                lat.append(m.latency_s * 1000.0)
            time.sleep(0.2)
        n0, t0 = rr.arm.joint_state_count, time.monotonic()
        time.sleep(1.0)
        hz.append((rr.arm.joint_state_count - n0) / (time.monotonic() - t0))
        stats = rr.stats()
    finally:
        rr.close()
    return {"command_to_motion_ms": lat, "joint_state_hz": hz, "stats": stats}


def bench_ros(config: Config, seed: int = 0, moves: int = 10, rules=None, mission: bool = True) -> dict:
    """``vineprune bench ros --json``: one line with ``command_to_motion_ms_median`` (execute to the arm seen
    moving, less the command's own time to move, against the simulated nodes in real time), ``joint_state_hz``
    (as the adapters receive them), ``frames_dropped`` (by the camera adapter over a real-time mission) and
    ``mission_time_ratio`` (that mission's robot time over the in-process one on the same seed: robot time runs
    on over ROS while the tree plans and fuses). ``same_decisions_lockstep``: the lockstep run agrees with the
    in-process one."""
    config = config.model_copy(deep=True)
    config.sim.seed = seed
    ros_cfg = Ros2Config.for_sim(pick_domain_id())
    ros_cfg.network.discovery_range = "localhost"
    sim = SimProcess(config, ros_cfg)
    try:
        sim.wait_ready(60.0)
        lat = bench_command_to_motion(ros_cfg, config, moves)
    finally:
        sim.stop()
        sim.cleanup()
    ms = lat["command_to_motion_ms"]
    out = {"bench": "ros", "seed": seed,
           "command_to_motion_ms_median": round(statistics.median(ms), 2) if ms else None,
           "command_to_motion_ms_max": round(max(ms), 2) if ms else None,
           "joint_state_hz": round(float(np.mean(lat["joint_state_hz"])), 1),
           "width": config.sim.camera.width, "height": config.sim.camera.height}
    if mission:
        t = time.perf_counter()
        ref = in_process_summary(config, rules=rules)
        t_in = time.perf_counter() - t
        t = time.perf_counter()
        rt = run_mission_via_ros(config, seed=seed, rules=rules, realtime=True)
        t_rt = time.perf_counter() - t
        t = time.perf_counter()
        ls = run_mission_via_ros(config, seed=seed, rules=rules)
        t_ls = time.perf_counter() - t
        out.update({
            "frames_dropped": rt.get("ros", {}).get("frames_dropped"),
            "frames_received": rt.get("ros", {}).get("frames_received"),
            "mission_time_ratio": round(rt["robot_time_s"] / ref["robot_time_s"], 3) if ref["robot_time_s"] else None,
            "robot_time_s_ros": rt["robot_time_s"], "robot_time_s_in_process": ref["robot_time_s"],
            "robot_time_s_lockstep": ls["robot_time_s"],
            "wall_s_in_process": round(t_in, 2), "wall_s_ros_realtime": round(t_rt, 2), "wall_s_ros_lockstep": round(t_ls, 2),
            "outcome_in_process": ref["outcome"], "outcome_ros": rt["outcome"], "outcome_lockstep": ls["outcome"],
            "same_decisions_realtime": compare_missions(ref, rt)["same_decisions"],
            "same_decisions_lockstep": compare_missions(ref, ls)["same_decisions"],
        })
    return out
