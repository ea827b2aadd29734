"""A deliberately simple rules stage for tree tests: one cut per region on the fused cane nearest the
region, 8 cm above its lowest point. It exercises the tree; the real rules are tested on their own."""

from __future__ import annotations

import numpy as np

from core.cut import Cut
from perception.rules_stage import RulesOutcome


def rule_cut(designation: str, point, axis, kind: str = "spur", organ_class: str = "cane") -> Cut:
    """A rules stage's cut at ``point`` on an organ along ``axis`` (base_link), with no window and no organ id."""
    axis = np.asarray(axis, float)
    return Cut(np.asarray(point, float), axis, designation=designation, kind=kind, role="kept_cane",
               organ_class=organ_class, direction=np.cross(axis, [0.0, 1.0, 0.0]),
               order=int(designation.rsplit(".", 1)[-1]))


def no_cut(*args, **kwargs) -> RulesOutcome:
    """A rules stage that plans no cut anywhere."""
    return RulesOutcome("clean cut")


def simple_rules(fusion, region, regions, views=None) -> RulesOutcome:
    canes = [i for i in fusion.instances if i.class_name == "cane" and i.points >= 30]
    if not canes:
        return RulesOutcome("clean cut")
    best = min(canes, key=lambda i: float(np.linalg.norm(i.centroid - region.target)))
    pts = fusion.cloud.points[fusion.cloud.instance == best.id]
    low = pts[np.argmin(pts[:, 2])]
    near = pts[np.abs(pts[:, 2] - (low[2] + 0.08)) < 0.01]
    if len(near) < 3:
        return RulesOutcome("clean cut")
    point = near.mean(axis=0)
    seg = pts[(pts[:, 2] > low[2] + 0.04) & (pts[:, 2] < low[2] + 0.12)]
    axis = np.linalg.svd(seg - seg.mean(axis=0))[2][0] if len(seg) > 5 else np.array([0.0, 0.0, 1.0])
    axis = axis if axis[2] >= 0 else -axis
    return RulesOutcome("spur cut", [rule_cut(f"1.{region.id}.1", point, axis)])


def small_config(seed: int = 1):
    """A quick mission: 424x240 frames, 2-3 regions, one detect pose."""
    from mission.config import Config

    cfg = Config()
    cfg.sim.seed = seed
    cfg.sim.camera.width, cfg.sim.camera.height = 424, 240
    cfg.sim.procedural.regions_per_side = (2, 3)
    cfg.mission.detect_yaw_offsets_rad = (0.0,)
    cfg.mission.detect_tilts_rad = ()
    return cfg


def run_mission(cfg=None, faults=None, rules=simple_rules, vine=None, report_dir=None, on_tick=None):
    from mission.sim_mission import build_sim_mission

    cfg = cfg or small_config()
    runner, sim, log = build_sim_mission(cfg, vine=vine, faults=faults, report_dir=report_dir, rules=rules)
    result = runner.run(on_tick=on_tick)
    log.close()
    return result, sim, runner
