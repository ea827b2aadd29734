"""Assembling a mission on the kinematic fake: the simulated robot, the oracle segmenter, the planning scene
(trellis, ground and platform known; the vine only as perceived), the rules stage and the report."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from behaviours.base import MissionServices
from hardware.interfaces import Camera
from mission.config import Config
from mission.region_pictures import RegionPictures
from mission.report import EventLog
from mission.runner import MissionRunner
from mission.segmenters import choose_segmenter
from perception.rules_stage import RulesStage
from planning.scene import PerceivedScene
from sim_hw.expected_cuts import expected_regions, stated_regions
from sim_hw.fault_injection import FaultyPlanner, FaultySegmenter
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.planning_scene import planning_world
from sim_hw.sim import SimRobot, build_sim
from sim_hw.vine import Vine


def truth_event(sim: SimRobot, config: Config | None = None) -> dict:
    """The simulated vine in base_link, for the recorder's ``truth/`` entities."""
    Tb = np.linalg.inv(sim.world.T_world_base)
    organs = [{"id": o.id, "class": o.kind, "points": (o.points @ Tb[:3, :3].T + Tb[:3, 3]).round(4).tolist()}
              for o in sim.vine.organs.values() if o.kind != "node"]
    return {"organs": organs, "expected_cuts": expected_cut_points(sim, config)}


def expected_cut_points(sim: SimRobot, config: Config | None = None) -> list[dict]:
    """The expert's cuts on the simulated vine (the primary expected plan of every region), in base_link."""
    cfg = config or Config()
    out = []
    for exp in expected_regions(sim.vine, sim.world.T_world_base, cfg.rules,
                                overrides=stated_regions(cfg.sim.vine, sim.vine)):
        for c in exp.plans[0].cuts:
            out.append({"point_m": c.point.round(4).tolist(), "label": f"{c.designation} {c.kind}"})
    return out


class _TimedCamera(Camera):
    """Wraps the fake camera to count the time spent rendering (simulator time, not mission compute)."""

    def __init__(self, camera) -> None:
        self._camera = camera
        self.seconds = 0.0

    def capture(self):
        t = time.perf_counter()
        try:
            return self._camera.capture()
        finally:
            self.seconds += time.perf_counter() - t

    def __getattr__(self, name):
        return getattr(self._camera, name)


def build_sim_mission(config: Config, vine: Vine | None = None, faults: list[str] | None = None,
                      report_dir: str | Path | None = None, rules=None, media: bool = False,
                      recorder_stream=None) -> tuple[MissionRunner, SimRobot, EventLog]:
    """The runner, the simulated robot and the report of a mission on the fake. ``rules`` replaces the rules
    stage (tests). With ``report_dir``, every region's picture goes to ``report_dir/regions`` as its work ends."""
    sim = build_sim(config.sim, config.robot, vine=vine, faults=faults)
    segmenter = choose_segmenter(config.perception.segmenter,  # a checkpoint that cannot be used stops us here
                                 lambda: OracleSegmenter(config.mission.segmentation_noise, seed=config.sim.seed))
    if vine is None:
        stated_regions(config.sim.vine, sim.vine)  # a vine file's statements are checked before the arm moves
    log = EventLog(report_dir, media=media)
    log.emit("mission_start", 0.0, vine=sim.vine.name, seed=config.sim.seed, faults=[s.text for s in sim.faults.specs])
    ground_z = float(np.linalg.inv(sim.world.T_world_base)[2, 3])

    def static_world():
        return planning_world(sim.world, sim.robot, config.planning.collision, vine_points_world=np.zeros((0, 3)),
                              keepout=True)

    scene = PerceivedScene.from_config(static_world, config.planning, ground_z)
    services = MissionServices(
        robot=sim.robot, planning=config.planning, scene=scene,
        segmenter=FaultySegmenter(segmenter, sim.faults, sim.clock),
        fusion=config.perception.fusion, rules=rules or RulesStage(config, sim.camera.intrinsics), log=log,
        mission=config.mission, planner_wrap=lambda planner: FaultyPlanner(planner, sim.faults, sim.clock))
    if report_dir is not None:
        services.region_ends.add(RegionPictures(Path(report_dir) / "regions", plant=getattr(services.rules, "plant", 1)))
    camera = _TimedCamera(sim.camera)
    hardware = sim.hardware
    hardware.camera = camera
    advance_s = [0.0]

    def advance(dt: float) -> None:
        t = time.perf_counter()
        sim.clock.advance(dt)
        advance_s[0] += time.perf_counter() - t

    recorder = None
    if recorder_stream is not None:
        from mission.recorder import RerunRecorder

        recorder = RerunRecorder(recorder_stream, log.load_arrays)
    runner = MissionRunner(hardware, services, advance, sim_time=lambda: camera.seconds + advance_s[0], recorder=recorder)
    sim.original_vine = sim.vine.copy()
    log.emit("truth", 0.0, **truth_event(sim, config))
    return runner, sim, log
