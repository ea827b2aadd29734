"""The follow-up scan's part in the rules: when it is asked for, and how its plant graph extends the kept cane."""

from __future__ import annotations

import numpy as np
import pytest

from bench.eval_rules import evaluate_vine, scan, sim_for
from mission.config import Config
from perception.follow_up import continuation, extend_cane, replan_with_follow_up
from perception.fusion import fuse_views
from perception.regions import RegionTarget
from perception.rules import assess_regions, plan_cuts
from perception.rules_config import RulesConfig
from perception.rules_stage import RulesStage
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.world import base_transform
from tests.rules_helpers import UP, Builder


def spur_with_cane(cane_length: float, nodes: tuple[float, ...], shift=(0.0, 0.0, 0.0)) -> tuple[Builder, dict]:
    """A dorsal spur with one vertical basal cane of ``cane_length`` (its seen part) and nodes at ``nodes``."""
    b = Builder()
    spur = b.on_cordon("spur", 0.0, UP, 0.10, 0.012)
    cane = b.on(spur, "cane", 0.03, (0.0, 0.2, 1.0), cane_length, 0.010)
    b.organs[cane].axis = b.organs[cane].axis + np.asarray(shift, float)
    return b, {"spur": spur, "cane": cane, "nodes": b.nodes(cane, list(nodes))}


def plan_of(b: Builder, root: int, cfg: RulesConfig | None = None):
    g = b.graph()
    region = next(r for r in assess_regions(g, cfg) if r.root == root)
    return plan_cuts(g, region, cfg), g


def test_a_cane_seen_ending_close_above_node_n_asks_for_a_follow_up_at_its_seen_end() -> None:
    b, ids = spur_with_cane(0.14, (0.05, 0.10))  # node 3 not seen; the cane seen 4 cm past node 2
    plan, g = plan_of(b, ids["spur"])
    assert plan.decision == "spur_cut" and any("node 3 not seen" in w for w in plan.warnings)
    assert plan.follow_up is not None and np.allclose(plan.follow_up, g.organs[ids["cane"]].end)
    assert plan.to_json()["follow_up_m"] == pytest.approx(list(plan.follow_up), abs=1e-5)


@pytest.mark.parametrize("length, nodes, within, why", [
    (0.30, (0.05, 0.10), 0.15, "seen 20 cm past node 2: node 3 is missing, not out of view"),
    (0.30, (0.05, 0.10, 0.17), 0.15, "node 3 seen"),
    (0.14, (0.05, 0.10), 0.0, "follow-ups off"),
])
def test_no_follow_up_when_node_n_plus_1_was_seen_or_is_missing_or_follow_ups_are_off(length, nodes, within, why) -> None:
    cfg = RulesConfig()
    cfg.placement.follow_up_within_m = within
    b, ids = spur_with_cane(length, nodes)
    assert plan_of(b, ids["spur"], cfg)[0].follow_up is None, why


def test_the_follow_up_extends_the_kept_cane_and_its_cut_moves_to_the_midpoint_of_nodes_2_and_3() -> None:
    b, ids = spur_with_cane(0.14, (0.05, 0.10))
    plan, g = plan_of(b, ids["spur"])
    assert plan.cuts[0].s == pytest.approx(0.10 + 0.035, abs=1e-3)  # eq. 4.5's d above node 2
    ob, oids = spur_with_cane(0.30, (0.05, 0.10, 0.19, 0.26))  # what both scans show: the whole cane
    other = ob.graph()
    assert continuation(g, ids["cane"], other).id == oids["cane"]
    new = replan_with_follow_up(g, plan, other)
    cane = g.organs[ids["cane"]]
    assert cane.length == pytest.approx(0.30, abs=2e-3)
    assert [round(n.parent_s, 3) for n in g.nodes_of(cane.id)] == pytest.approx([0.05, 0.10, 0.19, 0.26], abs=2e-3)
    assert new.decision == plan.decision and new.region is plan.region and new.follow_up is None
    assert new.cuts[0].s == pytest.approx((0.10 + 0.19) / 2.0, abs=1e-3)
    assert new.cuts[0].between == pytest.approx((0.10, 0.19), abs=2e-3)
    assert "extends it by 0.16" in new.warnings[0] and "adds nodes" in new.warnings[0]
    assert not any("node 3 not seen" in w for w in new.warnings)


def test_a_follow_up_that_shows_no_continuation_leaves_the_cuts_where_they_were() -> None:
    b, ids = spur_with_cane(0.14, (0.05, 0.10))
    plan, g = plan_of(b, ids["spur"])
    ob, _ = spur_with_cane(0.30, (0.05, 0.10, 0.19), shift=(0.0, 0.03, 0.0))  # 3 cm along the row: another cane
    new = replan_with_follow_up(g, plan, ob.graph())
    assert g.organs[ids["cane"]].length == pytest.approx(0.14, abs=1e-6)
    assert new.cuts[0].s == pytest.approx(plan.cuts[0].s, abs=1e-9)
    assert "shows no cane continuing it" in new.warnings[0]


def test_extend_cane_refuses_an_organ_that_is_not_a_cane() -> None:
    b, ids = spur_with_cane(0.14, (0.05, 0.10))
    g = b.graph()
    with pytest.raises(ValueError, match=f"organ {ids['spur']} is not a cane"):
        extend_cane(g, ids["spur"], g)


def test_on_a_simulated_arm_region_the_follow_up_finds_node_3_in_eval_and_in_the_missions_rules_stage() -> None:
    """Vine 35 (seed 0), region 6: a replacement cut whose kept cane runs out of the scan's views 4 cm above its
    node 2. Without the follow-up its cut lies 35 mm above node 2, 12 mm below the expected midpoint."""
    cfg = Config()
    sim = sim_for("perfect", cfg.sim)
    keep: list = []
    (res,) = evaluate_vine(35, 0, "perfect", sim, cfg.perception.fusion, cfg.rules, regions={6}, keep=keep)
    assert res.details["follow_up"] and res.category == "correct_cut", res.details
    assert "adds nodes" in res.details["warnings"][0]
    off = cfg.rules.model_copy(deep=True)
    off.placement.follow_up_within_m = 0.0
    (res_off,) = evaluate_vine(35, 0, "perfect", sim, cfg.perception.fusion, off, regions={6})
    assert not res_off.details["follow_up"] and res_off.category == "incorrect_length"

    # the mission's rules stage on the same two scans: the kept-cane cut moves to where eval put it
    exp, plan, _ = keep[0]
    vine = generate_vine(sim.procedural, 35)
    T = base_transform(sim.base)
    Tb = np.linalg.inv(T)
    K = intrinsics_from_config(sim.camera)
    renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
    seg = OracleSegmenter("perfect", seed=35)
    target_world = exp.truth.origin + np.array([0.0, 0.0, 0.10])
    frames, inst = scan(vine, renderer, target_world, T, K, sim, seg, np.random.default_rng(0))
    target = Tb[:3, :3] @ target_world + Tb[:3, 3]
    region = RegionTarget(7, "arm", target - np.array([0.0, 0.0, 0.10]), target, 1.0)
    stage = RulesStage(cfg, K)
    out = stage(fuse_views(frames, inst, cfg.perception.fusion), region, [region], views=(frames, inst))
    first = out.cuts
    assert out.follow_up is not None
    f2, i2 = scan(vine, renderer, T[:3, :3] @ out.follow_up + T[:3, 3], T, K, sim, seg, np.random.default_rng(1))
    again = stage.follow_up_of(fuse_views(frames + f2, inst + i2, cfg.perception.fusion), region)
    assert again.decision == "replacement_cut" and "adds nodes" in again.note and again.follow_up is None
    kept = next(c for c in again.cuts if c.role == "kept_cane")
    assert np.linalg.norm(kept.point - plan.cuts[0].point) < 0.003, (kept.point, plan.cuts[0].point)
    assert np.linalg.norm(kept.point - first[0].point) > 0.008  # it moved up towards the midpoint of nodes 2 and 3
    with pytest.raises(ValueError, match="not the region planned last"):
        stage.follow_up_of(None, RegionTarget(8, "spur", target, target, 1.0))
