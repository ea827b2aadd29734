"""The mission over ROS 2: the vineprune node on the real robot, and the simulated robot served as ROS 2 nodes.

Entry points (for the CLI):

- ``load_robot_config(path, overrides) -> (Config, Ros2Config)``: a config file with a ``ros2`` section.
- ``run_ros_mission(config, ros_cfg, ...) -> dict``: ``vineprune ros run``: waits for the robot, offers the
  start / pause / resume / stop services, runs the mission tree on the ROS 2 adapters, publishes the pruning
  points, the fused cloud, a tree snapshot per tick and the events; returns the summary.
- ``run_mission_via_ros(config, seed, report_dir, ...) -> dict``: ``vineprune mission --via-ros``: starts the
  simulated robot nodes in a subprocess on their own domain (discovery on localhost) and runs the mission
  through the adapters over Fast DDS; the summary carries the simulator's referee report.
- ``serve_sim`` (``vineprune sim serve-ros``) lives in ``sim_hw.ros_nodes``.
- ``compare_missions(a, b)``, ``in_process_summary(config)``: the same mission in process, for comparison.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import py_trees

from behaviours import keys
from behaviours.base import MissionServices
from behaviours.jobs import InlineJobs, ThreadJobs
from hardware.ros2.config import Ros2Config
from mission.config import Config, ConfigError, config_from_dict, read_config_data
from mission.region_pictures import RegionPictures
from mission.report import EventLog
from mission.runner import MissionResult, MissionRunner
from mission.summary import build_summary
from planning.collision import CollisionWorld
from planning.robot_model import RobotModel
from planning.scene import PerceivedScene

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------------------------------------- config
def load_robot_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> tuple[Config, Ros2Config]:
    """The mission config and the ``ros2`` section of one YAML file (``config/robot.yaml``). Dotted overrides
    starting with ``ros2.`` go to the ROS section. ConfigError names each bad key."""
    data, source = read_config_data(path, overrides)
    ros_data = data.get("ros2") if "ros2" not in Config.model_fields else (data.get("ros2") or {})
    if "ros2" not in Config.model_fields:
        data = {k: v for k, v in data.items() if k != "ros2"}
    try:
        ros_cfg = Ros2Config.model_validate(ros_data or {})
    except Exception as e:  # pydantic ValidationError: same format as the rest of the config
        from pydantic import ValidationError

        from mission.config import _format_errors

        if isinstance(e, ValidationError):
            raise ConfigError(_format_errors(e, source, prefix="ros2.")) from None
        raise
    return config_from_dict(data, source), ros_cfg


def site_world(robot: RobotModel, config: Config, ros_cfg: Ros2Config) -> CollisionWorld:
    """The static planning world of a real site (ground, wire, posts, platform) from ``ros2.scene``."""
    s = ros_cfg.scene
    cw = CollisionWorld(robot, config.planning.collision)
    cw.add_ground(s.ground_z_m)
    if s.wire_from_m is not None:
        cw.add_wire(np.array(s.wire_from_m), np.array(s.wire_to_m), s.wire_radius_m)
        if cw.cfg.row_keepout:
            cw.add_row_keepout(np.array(s.wire_from_m), np.array(s.wire_to_m), s.ground_z_m)
    for x, y in s.posts_xy_m:
        T = np.eye(4)
        T[:3, 3] = [x, y, s.ground_z_m + s.post_height_m / 2]
        cw.add_box("post", T, (s.post_size_m, s.post_size_m, s.post_height_m), kind="post")
    if s.platform_center_m is not None:
        T = np.eye(4)
        T[:3, 3] = s.platform_center_m
        sx, sy, sz = s.platform_size_m
        cw.add_box("platform", T, (sx, sy, sz), kind="box")
    cw.set_vine_points(np.zeros((0, 3)))
    return cw


# ---------------------------------------------------------------------------------------------- tree snapshot
def tree_snapshot(tree: py_trees.trees.BehaviourTree, tick: int, stamp: float) -> dict:
    """The tree at one tick, like py_trees_ros' snapshot stream: every behaviour with its id, parent,
    children, class, status and feedback message, and the tip."""
    nodes = []
    for b in tree.root.iterate():
        nodes.append({"id": str(b.id), "name": b.name, "class_name": type(b).__name__,
                      "parent_id": str(b.parent.id) if b.parent is not None else None,
                      "child_ids": [str(c.id) for c in b.children], "status": b.status.value,
                      "message": b.feedback_message})
    tip = tree.tip()
    return {"tick": tick, "stamp": round(stamp, 4), "root_id": str(tree.root.id),
            "tip": None if tip is None else tip.name, "behaviours": nodes}


def _cut_markers(record) -> list[dict]:
    return [{"designation": c.designation, "point": c.cut.point, "axis": c.cut.axis, "status": c.status}
            for r in record.regions for c in r.cuts]


# ---------------------------------------------------------------------------------------------- the node
class MissionNode:
    """Ties the runner to the node's services and publishers (operator commands are queued by the executor
    thread and applied between ticks on the runner's thread)."""

    def __init__(self, io, runner: MissionRunner | None = None, hardware=None) -> None:
        self.io = io
        self.runner = runner
        self.hardware = hardware  # the robot's (for the diagnostics; None: the mission's only)
        self._state: dict[str, Any] = {"state": "waiting_for_start"}
        io.status_source = self.status
        self.started = threading.Event()
        self.cancelled = False
        self.commands: queue.Queue[str] = queue.Queue()
        self._ticks = 0
        self._cut_sig: tuple[tuple[str, str], ...] | None = None
        self._fusion_id: int | None = None
        self._clouds: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        io.on_start = self._start
        io.on_pause = lambda: self._queue("pause")
        io.on_resume = lambda: self._queue("resume")
        io.on_stop = self._stop

    def _start(self) -> tuple[bool, str]:
        if self.started.is_set():
            return False, "the mission is already running"
        self.started.set()
        self._state = {"state": "running"}
        return True, "mission started"

    def status(self) -> tuple[dict, list[tuple[str, str, str, dict]]]:
        """The status message (the mission's state, step, region, cuts, robot time) and the diagnostics of the arm,
        the camera, the shears and the mission (``MissionInterface.status_source``; called on the executor's
        thread: it reads what ``on_tick`` last wrote and the hardware's own thread-safe state)."""
        st = dict(self._state)
        diags: list[tuple[str, str, str, dict]] = []
        hw = self.hardware
        if hw is not None:
            h = hw.arm.health()
            diags.append(("vineprune: arm", "error" if not h.ok else "ok",
                          "e-stop" if h.estop else (f"fault: {h.fault}" if h.fault else "ok"),
                          {"estop": h.estop, "fault": h.fault or ""}))
            cam = hw.camera
            received, dropped = getattr(cam, "received", None), getattr(cam, "frames_dropped", None)
            diags.append(("vineprune: camera", "warn" if not received else "ok",
                          "no frame yet" if not received else "streaming",
                          {"frames": received, "dropped": dropped, "captured": getattr(cam, "captured", None)}))
            try:
                shears = hw.shears.state().value
                level = "error" if shears == "fault" else "ok"
            except Exception as e:  # noqa: BLE001 - a diagnostic must never take the node down
                shears, level = f"unknown ({e})", "warn"
            diags.append(("vineprune: shears", level, shears, {"state": shears}))
            st["stamp_s"] = float(hw.clock.ros_now()) if hasattr(hw.clock, "ros_now") else 0.0
        outcome = st.get("outcome", "")
        level = "error" if outcome in ("aborted", "failed", "timeout") else "warn" if st["state"] == "stopping" else "ok"
        diags.append(("vineprune: mission", level, st["state"] + (f": {outcome}" if outcome else ""),
                      {k: v for k, v in st.items() if k not in ("state", "stamp_s")}))
        return st, diags

    def finish(self, result: MissionResult) -> None:
        """The mission ended: the status says how, at once."""
        self._state = {"state": "ended", "outcome": result.outcome, "reason": result.reason,
                       "robot_time_s": round(result.robot_time_s, 3), "cycle_time_s": round(result.cycle_time_s, 3)}
        self.io.publish_status(force=True)

    def _stop(self) -> tuple[bool, str]:
        if not self.started.is_set():
            self.cancelled = True
            self.started.set()
            return True, "mission cancelled before it started"
        self.commands.put("stop")
        return True, "stopping: the arm stops smoothly"

    def _queue(self, cmd: str) -> tuple[bool, str]:
        if not self.started.is_set():
            return False, "the mission has not started"
        self.commands.put(cmd)
        return True, f"{cmd} requested"

    def _note_state(self, runner: MissionRunner, now: float) -> None:
        """What the status says during the mission (published at once when the state changes)."""
        rec = runner.record
        region = runner.bb.get(keys.REGION)
        tip = runner.tree.tip()
        state = ("stopping" if runner.bb.get(keys.STOP) is not None else "paused" if runner.bb.get(keys.PAUSED)
                 else "running")
        cuts = [c for r in rec.regions for c in r.cuts]
        changed = state != self._state.get("state")
        self._state = {"state": state, "step": "" if tip is None else tip.name,
                       "region": None if region is None else int(region.id), "regions": len(rec.regions),
                       "cuts_planned": len(cuts), "cuts_executed": sum(c.status == "executed" for c in cuts),
                       "robot_time_s": round(float(now), 3)}
        if changed:
            self.io.publish_status(force=True)

    def wait_for_start(self, poll=None) -> bool:
        while not self.started.wait(0.1):
            if poll is not None and poll():
                return False
        return not self.cancelled

    def attach_log(self, events: EventLog) -> None:
        """Publish every mission event (not the per-tick ones: the snapshot carries those) as it is logged."""
        from mission.report import _jsonable

        def publish(kind: str, robot_time: float, data: dict[str, Any]) -> None:
            if kind != "tick":
                with contextlib.suppress(Exception):
                    self.io.publish_event({"kind": kind, "robot_time": round(float(robot_time), 4), **_jsonable(data)})

        events.tap(publish)

    def on_tick(self, runner: MissionRunner) -> None:
        while True:
            try:
                cmd = self.commands.get_nowait()
            except queue.Empty:
                break
            {"pause": runner.pause, "resume": runner.resume, "stop": runner.request_stop}[cmd]()
        self._ticks += 1
        now = runner.hardware.clock.now()
        self._note_state(runner, now)
        if self._ticks % self.io.cfg.snapshot_every_ticks == 0 and self.io.wants_snapshot():
            self.io.publish_snapshot(tree_snapshot(runner.tree, self._ticks, now))
        rec = runner.record
        cuts = _cut_markers(rec)
        sig = tuple((c["designation"], c["status"]) for c in cuts)
        if sig != self._cut_sig:
            self._cut_sig = sig
            self.io.publish_cuts(cuts, runner.hardware.clock.to_ros(now) if hasattr(runner.hardware.clock, "to_ros")
                                 else 0.0)
        fusion = runner.bb.get(keys.FUSION)
        if fusion is not None and id(fusion) != self._fusion_id:
            self._fusion_id = id(fusion)
            region = runner.bb.get(keys.REGION)
            c = fusion.cloud
            rid = np.full(len(c), -1 if region is None else int(region.id), np.int32)
            inst = np.where(c.instance >= 0, c.instance + (0 if region is None else 1000 * int(region.id)), -1)
            self._clouds.append((c.points, c.class_id, inst, rid))
            pts, cls, ins, reg = (np.concatenate([x[k] for x in self._clouds]) for k in range(4))
            self.io.publish_cloud(pts, cls, ins, reg)


# ---------------------------------------------------------------------------------------------- assembly
class _Pacer:
    """``advance(dt)`` on the robot: wait out the rest of the tick period (never catching up a late tick)."""

    def __init__(self) -> None:
        self.next: float | None = None

    def __call__(self, dt: float) -> None:
        now = time.monotonic()
        if self.next is None or now - self.next > dt:
            self.next = now
        self.next += dt
        wait = self.next - time.monotonic()
        if wait > 0:
            time.sleep(wait)


def build_ros_mission(config: Config, hardware, static_world, ground_z: float, segmenter, rules,
                      report_dir: str | Path | None = None, jobs: str = "inline",
                      advance=None) -> tuple[MissionRunner, EventLog]:
    """The runner on the ROS 2 hardware, with the same services the in-process mission has (with ``report_dir``,
    the region pictures too: the same tree tells them of each region's end with the adapters' frames)."""
    robot = RobotModel(config.robot)
    events = EventLog(report_dir)
    scene = PerceivedScene.from_config(static_world, config.planning, ground_z)
    services = MissionServices(
        robot=robot, planning=config.planning, scene=scene, segmenter=segmenter, fusion=config.perception.fusion,
        rules=rules, log=events, mission=config.mission, jobs=ThreadJobs() if jobs == "thread" else InlineJobs())
    if report_dir is not None:
        services.region_ends.add(RegionPictures(Path(report_dir) / "regions", plant=getattr(rules, "plant", 1)))
    runner = MissionRunner(hardware, services, advance or _Pacer())
    return runner, events


def _finish(result: MissionResult, events: EventLog, extra: dict | None = None) -> dict:
    summary = build_summary(result, None, extra)
    events.emit("mission_end", result.robot_time_s, outcome=result.outcome, reason=result.reason)
    events.write_json("summary.json", summary)
    events.close()
    return summary


def _default_segmenter(config: Config, ros_cfg: Ros2Config):
    """The network of ``perception.segmenter.source: model:FILE``; the oracle only when asked for by name and the
    simulated robot publishes the true labels (``ros2.camera.truth_*`` topics)."""
    from mission.segmenters import network_segmenter

    network = network_segmenter(config.perception.segmenter)
    if network is not None:
        return network
    if ros_cfg.camera.truth_class_topic and ros_cfg.camera.truth_instance_topic:
        from sim_hw.oracle_segmenter import OracleSegmenter

        return OracleSegmenter(config.mission.segmentation_noise, seed=config.sim.seed)
    raise ConfigError("perception.segmenter.source: oracle needs the simulated robot's true labels (ros2.camera.truth_* "
                      "topics); on a real robot give the organ network: --segmenter model:FILE (vineprune seg train)")


def _default_rules(config: Config, intrinsics):
    from perception.rules_stage import RulesStage

    return RulesStage(config, intrinsics)


def run_ros_mission(config: Config, ros_cfg: Ros2Config | None = None, report_dir: str | Path | None = None,
                    rules=None, segmenter=None, static_world=None, ground_z: float | None = None,
                    autostart: bool | None = None, jobs: str = "inline", ready_timeout_s: float | None = None,
                    vine_name: str = "robot", on_ready=None, lockstep: bool = False,
                    ros_args: list[str] | None = None) -> dict:
    """Run the mission tree on the robot over ROS 2 (the real one, or the simulated nodes) and return the
    summary. Waits for joint states, the controller, the shears service and a camera frame, then for the
    start service unless ``autostart`` (default ``ros2.node.autostart``). SIGINT and SIGTERM stop safely.

    ``static_world``: a callable giving the CollisionWorld of what is known before perception (default: the
    ``ros2.scene`` site); ``segmenter``: a perception Segmenter (default: the oracle when the camera has the
    simulator's truth topics); ``rules``: the rules stage (default: ``perception.rules_stage.RulesStage``);
    ``ros_args``: ``--ros-args ...`` (remappings, the namespace, use_sim_time; its parameters must already be in
    ``ros_cfg``: ``hardware.ros2.parameters.parameter_overrides``)."""
    from hardware.ros2.mission_io import MissionInterface
    from hardware.ros2.robot import connect

    ros_cfg = ros_cfg or Ros2Config()
    autostart = ros_cfg.node.autostart if autostart is None else autostart
    robot = RobotModel(config.robot)
    if static_world is None:
        def static_world():
            return site_world(robot, config, ros_cfg)

        ground_z = ros_cfg.scene.ground_z_m
    segmenter = segmenter or _default_segmenter(config, ros_cfg)
    rr = connect(ros_cfg, robot, name="vineprune_hw", lockstep=lockstep, ros_args=ros_args)
    try:
        driver = None
        if lockstep:
            from hardware.ros2.lockstep import LockstepDriver

            driver = LockstepDriver(rr)
            driver.wait_ready(ready_timeout_s or ros_cfg.arm.ready_timeout_s)
        rr.wait_ready(ready_timeout_s or ros_cfg.arm.ready_timeout_s)
        rules = rules or _default_rules(config, rr.camera.intrinsics)
        io = MissionInterface(rr.runtime, ros_cfg.node, ros_cfg)
        node = MissionNode(io, hardware=rr.hardware)
        if on_ready is not None:
            on_ready(rr)
        if not autostart:
            log.warning("vineprune: waiting for %s", ros_cfg.node.start_service)
            if not node.wait_for_start():
                return {"outcome": "stopped", "reason": "cancelled before the start"}
        rr.clock.rebase()  # robot time 0 at the start of the mission
        runner, events = build_ros_mission(config, rr.hardware, static_world, float(ground_z or 0.0), segmenter, rules,
                                           report_dir, jobs, advance=driver.advance if driver is not None else None)
        node.runner = runner
        node.attach_log(events)
        events.emit("mission_start", rr.clock.now(), vine=vine_name, seed=config.sim.seed, via="ros2")
        node.started.set()
        with runner.signals_stop():
            result = runner.run(on_tick=node.on_tick)
        node.finish(result)
        stats = rr.stats()
        if driver is not None:
            stats["lockstep_wait_s"] = {k: round(v, 2) for k, v in driver.wait_s.items()}
        return _finish(result, events, {"ros": stats, "published": dict(io.published)})
    finally:
        rr.close()


# ---------------------------------------------------------------------------------------------- via ROS on the simulator
def pick_domain_id() -> int:
    """A domain id for a private simulated robot: 20..99 from the process id and the clock (loopback discovery
    keeps it off the network; two runs on one machine are unlikely to meet)."""
    return 20 + (os.getpid() * 7919 + int(time.time() * 1000)) % 80


class SimProcess:
    """The simulated robot nodes in a child process (``python -m sim_hw.ros_nodes``) on the given domain."""

    def __init__(self, config: Config, ros_cfg: Ros2Config, faults: list[str] | None = None, node_cfg=None,
                 workdir: str | Path | None = None) -> None:
        from hardware.ros2.runtime import network_env

        self._tmp = tempfile.TemporaryDirectory(prefix="vineprune-sim-") if workdir is None else None
        self.dir = Path(self._tmp.name) if self._tmp is not None else Path(str(workdir))
        self.dir.mkdir(parents=True, exist_ok=True)
        self.report_path = self.dir / "sim_report.json"
        self.log_path = self.dir / "sim.log"
        spec = {"sim": config.sim.model_dump(mode="json"), "robot": config.robot.model_dump(mode="json"),
                "ros2": ros_cfg.model_dump(mode="json"), "faults": list(faults or []),
                "node": node_cfg.model_dump(mode="json") if node_cfg is not None else {},
                "report": str(self.report_path)}
        spec_path = self.dir / "sim_spec.json"
        spec_path.write_text(json.dumps(spec))
        self._log = open(self.log_path, "w", encoding="utf-8")  # noqa: SIM115
        self.proc = subprocess.Popen([sys.executable, "-m", "sim_hw.ros_nodes", "--spec", str(spec_path)],
                                     cwd=ROOT, env=network_env(ros_cfg.network), stdout=subprocess.PIPE,
                                     stderr=self._log, text=True)
        self.ready: dict | None = None

    def wait_ready(self, timeout_s: float = 60.0) -> dict:
        box: list[str] = []
        stdout = self.proc.stdout
        assert stdout is not None  # opened as a pipe
        th = threading.Thread(target=lambda: box.append(stdout.readline()), daemon=True)
        th.start()
        th.join(timeout_s)
        line = box[0] if box else ""
        if not line.strip():
            self.stop()
            raise RuntimeError(f"the simulated robot did not start within {timeout_s:.0f} s; see {self.log_path}:\n"
                               + self.log_path.read_text()[-2000:])
        self.ready = json.loads(line)
        return self.ready

    def stop(self, timeout_s: float = 15.0) -> dict | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        rep = json.loads(self.report_path.read_text()) if self.report_path.is_file() else None
        return rep

    def cleanup(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()


def run_mission_via_ros(config: Config, seed: int | None = None, report_dir: str | Path | None = None,
                        faults: list[str] | None = None, rules=None, vine: str | None = None,
                        domain_id: int | None = None, node_cfg=None, ros_cfg: Ros2Config | None = None,
                        ready_timeout_s: float = 60.0, realtime: bool = False) -> dict:
    """``vineprune mission --via-ros``: serve the simulated robot as ROS 2 nodes in a child process (its own
    domain id, discovery on localhost), run the mission through the ROS 2 adapters over Fast DDS, and return
    the summary with the simulator's referee report (``referee``, ``collisions``, ``shears_closes``, ...) and the
    ROS figures (``ros``: joint states, frames received / dropped; ``sim_ros``: what the nodes published).

    By default the simulator steps in lockstep with the tree (it steps when the mission advances and renders
    when the camera is asked): the same decisions and cuts as the in-process mission on the same seed, with
    every command, state and image going through ROS 2 messages and the adapters. ``realtime``: the
    simulator runs in real time and streams frames (like the robot), so timings, latencies and the adapters'
    watchdogs are exercised; the outcome may then differ from the in-process one where perception is marginal."""
    from sim_hw.planning_scene import planning_world
    from sim_hw.ros_nodes import SimRosConfig
    from sim_hw.sim import build_sim

    node_cfg = (node_cfg or SimRosConfig()).model_copy(deep=True)
    if not realtime:
        node_cfg.lockstep = True
        node_cfg.wrap_continuous = False  # bit-exact joint positions (wrapping and unwrapping rounds)
    lockstep = node_cfg.lockstep
    ros_cfg = (ros_cfg or Ros2Config.for_sim()).model_copy(deep=True)
    if lockstep:  # robot time stands still while a frame is on its way: wait for it, however long DDS takes
        ros_cfg.camera.capture_wait_s = 5.0
        ros_cfg.camera.pose_timeout_s = 2.0

    config = config.model_copy(deep=True)
    if seed is not None:
        config.sim.seed = seed
    if vine is not None:
        config.sim.vine = vine
    ros_cfg.network.discovery_range = "localhost"
    ros_cfg.network.domain_id = pick_domain_id() if domain_id is None else domain_id
    if not ros_cfg.camera.truth_class_topic:
        ros_cfg.camera.truth_class_topic = Ros2Config.for_sim().camera.truth_class_topic
        ros_cfg.camera.truth_instance_topic = Ros2Config.for_sim().camera.truth_instance_topic
    # What the robot knows before perception: the site (trellis, posts, ground, platform) of the simulated
    # vineyard, as the in-process mission has it. The fake built here is never stepped.
    local = build_sim(config.sim, config.robot)
    ground_z = float(np.linalg.inv(local.world.T_world_base)[2, 3])

    def static_world():
        return planning_world(local.world, local.robot, config.planning.collision, vine_points_world=np.zeros((0, 3)),
                              keepout=True)

    sim = SimProcess(config, ros_cfg, faults, node_cfg, workdir=Path(report_dir) / "sim" if report_dir else None)
    wall0 = time.perf_counter()
    summary: dict = {}
    ready: dict | None = None
    try:
        ready = sim.wait_ready(ready_timeout_s)
        ros_cfg.node.autostart = True
        summary = run_ros_mission(config, ros_cfg, report_dir, rules=rules, static_world=static_world,
                                  ground_z=ground_z, autostart=True, vine_name=local.vine.name,
                                  ready_timeout_s=ready_timeout_s, lockstep=lockstep)
    finally:
        rep = sim.stop()
        sim.cleanup()
    if rep is not None:
        summary.update(referee_fields(rep))
        summary.update({"via": "ros2", "lockstep": lockstep, "domain_id": ros_cfg.network.domain_id,
                        "organs_cut": rep.get("organs_cut", []),
                        "sim_ros": rep.get("ros", {}), "wall_time_s": round(time.perf_counter() - wall0, 2),
                        "sim_ready": ready})
        if report_dir is not None:
            Path(report_dir, "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    return summary


def referee_fields(rep: dict) -> dict:
    """The summary fields ``build_summary`` takes from the simulator's referee, from its report."""
    return {"collisions": len(rep["collisions"]), "limit_violations": len(rep["limit_violations"]),
            "shears_closes": [c["outcome"] for c in rep["cuts"]], "faults_fired": rep["faults_fired"], "referee": rep}


def _json_default(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return str(v)


# ---------------------------------------------------------------------------------------------- comparison
def mission_decisions(summary: dict) -> list[tuple]:
    """What must agree between two runs of one seed: per region its status, decision and cuts (designation,
    status)."""
    return [(r["id"], r["status"], r["decision"], tuple((c["designation"], c["status"]) for c in r["cuts"]))
            for r in summary["regions"]]


def compare_missions(a: dict, b: dict) -> dict:
    """Decisions and cuts of two summaries: ``same_decisions`` and the largest cut-point distance (m)."""
    da, db = mission_decisions(a), mission_decisions(b)
    pa = {c["designation"]: np.array(c["point_m"]) for r in a["regions"] for c in r["cuts"]}
    pb = {c["designation"]: np.array(c["point_m"]) for r in b["regions"] for c in r["cuts"]}
    common = sorted(set(pa) & set(pb))
    dist = [float(np.linalg.norm(pa[k] - pb[k])) for k in common]
    return {"same_decisions": da == db, "a": da, "b": db, "max_cut_point_distance_m": max(dist) if dist else 0.0,
            "cuts_a": a.get("cuts_executed"), "cuts_b": b.get("cuts_executed"),
            "organs_cut_a": a.get("organs_cut"), "organs_cut_b": b.get("organs_cut")}


def in_process_summary(config: Config, faults: list[str] | None = None, rules=None) -> dict:
    """The same mission on the fake in this process (the reference of ``mission_time_ratio``)."""
    from mission.sim_mission import build_sim_mission

    runner, sim, events = build_sim_mission(config, faults=faults, rules=rules)
    result = runner.run()
    events.close()
    return build_summary(result, sim, {"organs_cut": sorted({c.organ for c in sim.world.cuts if c.outcome == "cut"})})


# ---------------------------------------------------------------------------------------------- stand-in CLI
def main(argv: list[str] | None = None) -> int:
    """``python -m mission.ros_mission {run,serve,mission}``: the ROS 2 commands with the options ``vineprune`` does not
    have yet (``run --autostart``; ``serve`` with a robot config's ``ros2`` section); ``vineprune ros run``, ``vineprune
    sim serve-ros`` and ``vineprune mission --via-ros`` are the same functions."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m mission.ros_mission", description=main.__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    run = sub.add_parser("run", help="the mission on the robot over ROS 2 (waits for /vineprune/start)")
    run.add_argument("--config", default=str(ROOT / "config" / "robot.yaml"))
    run.add_argument("--report")
    run.add_argument("--autostart", action="store_true")
    serve = sub.add_parser("serve", help="serve the simulated robot as ROS 2 nodes (real time)")
    for sp in (serve,):
        sp.add_argument("--seed", type=int)
        sp.add_argument("--vine")
        sp.add_argument("--fault", action="append", default=[])
        sp.add_argument("--domain", type=int)
        sp.add_argument("--config")
    mission = sub.add_parser("mission", help="a mission through ROS 2 against the simulated nodes")
    mission.add_argument("--seed", type=int, default=0)
    mission.add_argument("--vine")
    mission.add_argument("--fault", action="append", default=[])
    mission.add_argument("--report")
    mission.add_argument("--config")
    mission.add_argument("--realtime", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from mission.report import ReportDirError
    from sim_hw.faults import FaultSpecError
    from sim_hw.vine import VineError

    try:
        return _main(args)
    except (ConfigError, ReportDirError, VineError, FaultSpecError) as e:  # bad input: one line, exit 2
        print(f"error: {e}", file=sys.stderr)
        return 2


def _main(args) -> int:
    from mission.config import load_config
    from mission.outcome import exit_code
    from mission.report import prepare_report_dir

    if args.cmd == "run":
        config, ros_cfg = load_robot_config(args.config)
        if args.report:
            prepare_report_dir(args.report)
        summary = run_ros_mission(config, ros_cfg, args.report, autostart=args.autostart or None)
        print(json.dumps({k: summary.get(k) for k in ("outcome", "reason", "robot_time_s", "cuts_executed")}))
        return exit_code(summary.get("outcome", "failed"))
    if args.cmd == "serve":
        from sim_hw.ros_nodes import serve_sim

        config, ros_cfg = load_robot_config(args.config)
        sim_ros = Ros2Config.for_sim()
        if not ros_cfg.camera.truth_class_topic:  # the oracle segmenter needs the true ids
            ros_cfg.camera.truth_class_topic = sim_ros.camera.truth_class_topic
            ros_cfg.camera.truth_instance_topic = sim_ros.camera.truth_instance_topic
        if ros_cfg.network.discovery_range == "system_default":
            ros_cfg.network.discovery_range = "localhost"
        serve_sim(config, args.seed, args.vine, args.fault, ros_cfg=ros_cfg, domain_id=args.domain)
        return 0
    config = load_config(getattr(args, "config", None))
    if args.report:
        prepare_report_dir(args.report)
    summary = run_mission_via_ros(config, args.seed, args.report, args.fault, vine=args.vine, realtime=args.realtime)
    print(json.dumps({k: summary.get(k) for k in ("outcome", "reason", "robot_time_s", "cuts_executed", "collisions",
                                                     "lockstep", "wall_time_s")}))
    return exit_code(summary.get("outcome", "failed"))


if __name__ == "__main__":
    sys.exit(main())
