"""The whole mission through DDS: the simulated robot nodes in a child process, the mission tree on the ROS 2
adapters, the vineprune node's services and publications."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from PIL import Image

pytest.importorskip("rclpy")
# A hang guard, not a performance bound: a lockstep mission over DDS costs 0.05-0.25 s of wall time a tick on a
# 2-core machine, more on a loaded CI runner. The missions here are on a one-region vine (about 250 ticks, 12-15 s
# of robot time), so that even at 1 s a tick they end well inside it; the longer missions are `vineprune bench ros`'s.
pytestmark = [pytest.mark.timeout(420), pytest.mark.serial]  # real time and DDS: alone, after the parallel part

from hardware.ros2.runtime import RosRuntime, qos  # noqa: E402
from mission.ros_mission import compare_missions, in_process_summary, run_mission_via_ros, run_ros_mission  # noqa: E402
from tests.mission_helpers import simple_rules, small_config  # noqa: E402
from tests.ros2_helpers import next_domain, ros_config, sim_nodes, wait_until  # noqa: E402


def dds_config():
    """The DDS missions' config: ``small_config`` on a vine with one pruning region a side of the trunk, of which the
    detect pose sees one (seed 1: one region, one cut, about 250 ticks)."""
    cfg = small_config(seed=1)
    cfg.sim.procedural.regions_per_side = (1, 1)
    return cfg


class Observer:
    """A node on the mission's domain that keeps what the vineprune node publishes."""

    def __init__(self, ros_cfg) -> None:
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        self.rt = RosRuntime(ros_cfg.network, name="observer")
        n, c = self.rt.node, ros_cfg.node
        self.markers, self.cloud, self.events, self.snapshots = None, None, [], []
        n.create_subscription(MarkerArray, c.markers_topic, lambda m: setattr(self, "markers", m), qos(1, latched=True))
        n.create_subscription(PointCloud2, c.cloud_topic, lambda m: setattr(self, "cloud", m), qos(1, latched=True))
        n.create_subscription(String, c.events_topic, lambda m: self.events.append(json.loads(m.data)), qos(200, latched=True))
        n.create_subscription(String, c.snapshot_topic, lambda m: self.snapshots.append(m.data), qos(10))

    def close(self) -> None:
        self.rt.close()


def test_mission_over_dds_in_lockstep_matches_the_in_process_mission(tmp_path) -> None:
    """The acceptance run (seed 1, small frames, one region): the simulator steps with the tree, every command, joint
    state and image goes through Fast DDS and the adapters, and the mission makes the same decisions and the
    same cuts as in process, at the same robot times. The node published the pruning points, the fused cloud,
    tree snapshots and the events."""
    from hardware.ros2.config import Ros2Config
    from hardware.ros2.mission_io import read_cloud

    cfg = dds_config()
    t0 = time.perf_counter()
    ref = in_process_summary(cfg, rules=simple_rules)
    wall_ref = time.perf_counter() - t0
    domain = next_domain()
    obs = Observer(Ros2Config.for_sim(domain))
    try:
        t0 = time.perf_counter()
        via = run_mission_via_ros(cfg, report_dir=tmp_path, rules=simple_rules, domain_id=domain)
        wall = time.perf_counter() - t0
        assert wait_until(lambda: any(e["kind"] == "mission_end" for e in obs.events), 5.0)
    finally:
        obs.close()
    assert via["lockstep"] and ref["outcome"] == "completed" and via["outcome"] == "completed", via.get("reason")
    cmp = compare_missions(ref, via)
    assert cmp["same_decisions"], cmp
    # the summaries round cut points to 0.1 mm: the same point within floating-point noise may round one step apart
    assert cmp["max_cut_point_distance_m"] <= 1e-4 * np.sqrt(3) + 1e-9, cmp
    assert via["robot_time_s"] == ref["robot_time_s"] and via["ticks"] == ref["ticks"]
    assert via["organs_cut"] == ref["organs_cut"] and via["shears_closes"] == ref["shears_closes"]
    assert via["collisions"] == 0 and via["limit_violations"] == 0 and via["sim_ros"]["rejected"] == 0
    assert via["ros"]["frames_dropped"] == 0 and via["ros"]["frames_captured"] >= 12
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "events.jsonl").is_file()
    assert json.loads((tmp_path / "summary.json").read_text())["referee"]["cuts"]
    for r in via["regions"]:  # the region pictures, drawn on the adapters' 424 x 240 frames, upright, upscaled
        with Image.open(tmp_path / "regions" / f"1.{r['id']}.png") as image:
            assert image.size[0] in (848, 720) and image.size[1] > 480, r  # 424 px twice, or turned: 240 px 3 times
    # what the node published
    designations = sorted(c["designation"] for r in via["regions"] for c in r["cuts"])
    labels = sorted(m.text for m in obs.markers.markers if m.text)
    assert labels == designations and all(lbl.count(".") == 2 for lbl in labels)
    cloud = read_cloud(obs.cloud)
    assert {f.name for f in obs.cloud.fields} >= {"x", "y", "z", "class_id", "instance"}
    assert len(cloud) > 1000 and set(np.unique(cloud["class_id"])) <= set(range(6))
    assert np.all(np.isfinite(cloud["x"]))
    kinds = {e["kind"] for e in obs.events}
    assert {"mission_start", "decision", "cut", "mission_end"} <= kinds
    snap = json.loads(obs.snapshots[-1])
    assert snap["behaviours"] and snap["root_id"] and {"status", "parent_id", "child_ids"} <= set(snap["behaviours"][0])
    # the lockstep's overhead is benchmarked by `vineprune bench ros`; here only a stall shows. Its wall time is
    # DDS round trips, one set per tick (about 0.1 s a tick here, 15 times the in-process run's compute), so the
    # bound is per tick, generous for slow shared CI machines
    assert wall < 0.5 * via["ticks"] + 30.0, (wall, via["ticks"], wall_ref)


def _failures(report_dir) -> list[str]:
    """The failures, recoveries and aborted motions of a mission's report: what an assertion on its outcome shows, since
    pytest keeps only the last few runs' report directories."""
    path = report_dir / "events.jsonl"
    if not path.is_file():
        return []
    events = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [f"{e['robot_time']:.2f} s {e['kind']} {e.get('step')}: {e.get('message') or e.get('name') or e.get('error')}"
            for e in events if e["kind"] in ("failure", "recovery") or e["kind"] == "motion_end" and e.get("error")]


def test_mission_over_dds_in_real_time(tmp_path) -> None:
    """The simulated robot in real time (joint states at 100 Hz, frames streamed): the adapters' timing,
    tracking and validation on a whole mission. Robot time runs on while the tree thinks, so it is longer than
    in process; where perception is marginal the outcome may differ from it, so only safety is compared. The vine of
    ``small_config`` (three regions, about 35 s of robot time): real time, not DDS round trips, sets its length, and
    its late steps are counted against enough steps to be a fraction."""
    cfg = small_config(seed=1)
    via = run_mission_via_ros(cfg, report_dir=tmp_path, rules=simple_rules, realtime=True, domain_id=next_domain())
    assert not via["lockstep"] and via["outcome"] == "completed", (via.get("reason"), _failures(tmp_path))
    assert via["collisions"] == 0 and via["limit_violations"] == 0
    # A trajectory is refused only after the simulator itself stalled (its stepping thread starved by the host: the
    # joint states stop, the adapter's watchdog stops the arm, and the plan made before starts where the arm no longer
    # is); the mission recovers and goes on. Without a stall, none.
    assert via["sim_ros"]["rejected"] <= via["sim_ros"]["stalls"], via["sim_ros"]
    assert via["cuts_executed"] >= 1 and "cut" in via["shears_closes"]
    assert via["ros"]["joint_states"] > 80 * via["robot_time_s"]  # about 100 Hz all along
    assert via["ros"]["frames_captured"] >= 12
    assert via["ros"]["frames_dropped"] <= 0.1 * via["ros"]["frames_received"]
    # Steps more than 50 ms behind real time (the stepping thread starved by the tree's numpy work and the host's
    # other processes on 2 cores): rare, not none. Idle here a run has 1-6 short stalls (12 late steps, the worst
    # 82 ms behind); a CI run once had 29 late steps of 4149. Real time means behind for under 2 % of the steps
    # and no stall near a second (that would be a hang, not starvation).
    sim = via["sim_ros"]
    assert sim["late_steps"] <= 0.02 * sim["steps"] and sim["worst_lag_ms"] < 1000.0, sim


def _call(rt, name: str, timeout_s: float = 5.0):
    from std_srvs.srv import Trigger

    client = rt.node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=timeout_s), name
    fut = client.call_async(Trigger.Request())
    assert wait_until(fut.done, timeout_s)
    return fut.result()


def test_node_services_start_pause_resume_stop(robot) -> None:
    from behaviours import keys
    from sim_hw.planning_scene import planning_world
    from sim_hw.sim import build_sim

    cfg = dds_config()
    ros = ros_config()
    local = build_sim(cfg.sim, cfg.robot)

    def static_world():
        return planning_world(local.world, local.robot, cfg.planning.collision, vine_points_world=np.zeros((0, 3)))

    out: dict = {}
    runners: list = []

    def run() -> None:
        out.update(run_ros_mission(cfg, ros, rules=simple_rules, static_world=static_world,
                                   ground_z=float(np.linalg.inv(local.world.T_world_base)[2, 3]), autostart=False,
                                   on_ready=lambda rr: runners.append(rr)))

    sim_cfg = cfg.sim.model_copy(deep=True)
    with sim_nodes(ros, sim_cfg=sim_cfg) as sim, RosRuntime(ros.network, name="operator") as op:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import String

        states: list[dict] = []
        diagnostics: list = []
        op.node.create_subscription(String, ros.node.status_topic, lambda m: states.append(json.loads(m.data)),
                                    qos(depth=50, latched=True))
        op.node.create_subscription(DiagnosticArray, ros.node.diagnostics_topic, diagnostics.append, qos(depth=50))
        th = threading.Thread(target=run, daemon=True)
        th.start()
        assert wait_until(lambda: bool(runners), 30.0)
        # idle, waiting for the start: the status and the diagnostics come all the same
        assert wait_until(lambda: any(s["state"] == "waiting_for_start" for s in states) and bool(diagnostics), 10.0)
        names = {st.name: st for st in diagnostics[-1].status}
        assert set(names) == {"vineprune: arm", "vineprune: camera", "vineprune: shears", "vineprune: mission"}
        assert names["vineprune: arm"].level == b"\x00" and names["vineprune: shears"].message == "open"
        assert not _call(op, ros.node.pause_service).success  # nothing to pause before the start
        time.sleep(0.5)
        assert np.allclose(sim.arm.q, local.robot.named("fold"))  # waits for the start service
        assert _call(op, ros.node.start_service).success
        assert not _call(op, ros.node.start_service).success  # already running
        assert wait_until(lambda: np.max(np.abs(sim.arm.qd)) > 0.01, 10.0)  # moving to detect
        assert _call(op, ros.node.pause_service).success
        import py_trees

        bb = py_trees.blackboard.Blackboard
        assert wait_until(lambda: bb.exists(keys.PAUSED) and bb.get(keys.PAUSED), 5.0)
        assert _call(op, ros.node.resume_service).success
        assert wait_until(lambda: not bb.get(keys.PAUSED), 5.0)
        assert _call(op, ros.node.stop_service).success
        th.join(30.0)
        assert not th.is_alive()
        assert wait_until(lambda: states[-1]["state"] == "ended", 5.0)
    assert out["outcome"] == "stopped" and "operator" in out["reason"]
    seen = [s["state"] for s in states]
    assert {"waiting_for_start", "running", "paused", "stopping", "ended"} <= set(seen), seen
    assert states[-1]["outcome"] == "stopped" and seen.index("paused") < seen.index("stopping")


@pytest.mark.slow
def test_mission_over_dds_recovers_from_an_abort_and_a_jam(tmp_path) -> None:
    """In lockstep with injected faults: the abort is seen as a following error (the topic interface has no
    other feedback), so it is noticed a tick or two later than in process; the decisions and cuts agree."""
    cfg = dds_config()
    faults = ["exec_abort@cut=1", "shears_jam@n=1"]
    ref = in_process_summary(cfg, rules=simple_rules, faults=faults)
    via = run_mission_via_ros(cfg, report_dir=tmp_path, rules=simple_rules, faults=faults, domain_id=next_domain())
    assert via["outcome"] == "completed", via.get("reason")
    assert {"replan_after_abort", "retract_retry_after_jam"} <= set(via["recoveries"])
    assert via["collisions"] == 0 and via["limit_violations"] == 0
    assert "jam" in via["shears_closes"] and "cut" in via["shears_closes"]
    assert compare_missions(ref, via)["same_decisions"]
    assert abs(via["robot_time_s"] - ref["robot_time_s"]) < 1.0


@pytest.mark.slow
def test_mission_over_dds_estop_aborts_safely(tmp_path) -> None:
    cfg = dds_config()
    via = run_mission_via_ros(cfg, report_dir=tmp_path, rules=simple_rules, faults=["estop@t=6"], realtime=True,
                              domain_id=next_domain())
    assert via["outcome"] == "aborted"
    assert via["collisions"] == 0
    assert any(f["kind"] == "estop" for f in via["faults_fired"])
