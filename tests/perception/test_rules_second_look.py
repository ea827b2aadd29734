"""The second look: a region whose second cut found no point clear of the kept cane is scanned again with a wider
pattern and planned again from both scans (``CutPlan.second_look``), in the rules evaluation and in the mission's
rules stage."""

from __future__ import annotations

import numpy as np
import pytest

import bench.eval_rules as eval_rules
from bench.eval_rules import evaluate_vine, scan, sim_for
from mission.config import Config
from perception.fusion import fuse_views
from perception.plant_types import PlantGraphError
from perception.regions import RegionTarget
from perception.rules_stage import RulesStage
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.world import base_transform


def test_a_basal_cane_fused_into_its_spur_is_told_apart_by_the_second_look_in_eval_and_in_the_missions_stage(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Vine 39 (seed 0), region 3: the first scan fuses the basal cane's lower part into its spur; the cane's piece
    starts 4 cm up, unattached, and another cane is kept. Its spur's second cut then finds no point clear of it:
    the second look, 1.6 times wider, separates them, and the base-bud cut lands on the expected cane."""
    cfg = Config()
    sim = sim_for("perfect", cfg.sim)
    keep: list = []
    (res,) = evaluate_vine(39, 0, "perfect", sim, cfg.perception.fusion, cfg.rules, regions={3}, keep=keep)
    assert res.details["second_look"] and res.category == "correct_cut", res.details
    off = cfg.rules.model_copy(deep=True)
    off.placement.second_look_scale = 0.0
    (res_off,) = evaluate_vine(39, 0, "perfect", sim, cfg.perception.fusion, off, regions={3})
    assert not res_off.details["second_look"] and res_off.category == "incorrect_cane", res_off.details

    # the mission's rules stage on the first scan asks for the second look, with the configured factor
    exp = keep[0][0]
    vine = generate_vine(sim.procedural, 39)
    T = base_transform(sim.base)
    Tb = np.linalg.inv(T)
    K = intrinsics_from_config(sim.camera)
    renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
    target_world = exp.truth.origin + np.array([0.0, 0.0, 0.10])
    frames, inst = scan(vine, renderer, target_world, T, K, sim, OracleSegmenter("perfect", seed=39),
                        np.random.default_rng(0))
    target = Tb[:3, :3] @ target_world + Tb[:3, 3]
    region = RegionTarget(4, "spur", target - np.array([0.0, 0.0, 0.10]), target, 1.0)
    stage = RulesStage(cfg, K)
    out = stage(fuse_views(frames, inst, cfg.perception.fusion), region, [region], views=(frames, inst))
    assert out.second_look == cfg.rules.placement.second_look_scale == 1.6
    assert stage.plans[4].second_look

    # a second look whose cloud the rules cannot read leaves the first plan, as the mission's branch does
    real, calls = eval_rules.build_plant_graph, []

    def fails_the_second_time(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise PlantGraphError("no cordon in the cloud")
        return real(*args, **kwargs)

    monkeypatch.setattr(eval_rules, "build_plant_graph", fails_the_second_time)
    (res_failed,) = evaluate_vine(39, 0, "perfect", sim, cfg.perception.fusion, cfg.rules, regions={3})
    assert len(calls) == 2 and res_failed.error is None
    assert not res_failed.details["second_look"] and res_failed.category == "incorrect_cane"
    assert res_failed.details["checks"] == res_off.details["checks"]
