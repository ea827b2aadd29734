"""The decision table and cut placement on small plant graphs built by hand (every row, every cut type)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from pydantic import ValidationError

from perception.rules import (
    assess_regions,
    clearance,
    decide,
    eq45_point,
    hidden_first_node,
    parent_cut_point,
    parent_span,
    plan_cuts,
)
from perception.rules_config import Conditions, DecisionRow, PlacementConfig, RulesConfig
from tests.rules_helpers import CORDON_X, CORDON_Z, UP, Builder, spur_region, unit


def plan_of(builder: Builder, root: int, config: RulesConfig | None = None, plant: int = 1):
    g = builder.graph()
    regions = assess_regions(g, config)
    region = next(r for r in regions if r.root == root)
    return plan_cuts(g, region, config, plant=plant), region, g


def near(a, b, tol=1e-3) -> bool:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b))) <= tol


# ---------------------------------------------------------------------------------------------- table rows
def test_spur_cut_on_a_spur_keeps_two_count_nodes_and_cuts_the_spur_above_the_cane():
    b, ids = spur_region()
    plan, region, _ = plan_of(b, ids["spur"])
    assert region.location == "dorsal" and region.basal_cane == ids["cane"] and region.basal_parent == "spur"
    assert region.vertical and region.vigour_in_band and not region.new
    assert plan.decision == "spur_cut" and plan.rule == 3
    d = unit((0.0, 0.5, 1.0))
    origin = np.array([CORDON_X, 0.0, CORDON_Z + 0.03])
    first, second = plan.cuts
    assert first.role == "kept_cane" and first.organ == ids["cane"] and first.designation == "1.1.1"
    assert near(first.point, origin + 0.125 * d)  # midpoint of node 2 (0.09) and node 3 (0.16)
    assert first.between == pytest.approx((0.09, 0.16))
    assert second.role == "parent" and second.organ == ids["spur"] and second.designation == "1.1.2"
    # Half way between where the two canes emerge from the spur (Fig. 5.6): 0.03 + 0.0134 cos(26.6) and 0.08 + 0.012.
    emerge = (0.03 + 0.006 / np.sin(np.arctan(0.5)) * np.cos(np.arctan(0.5)), 0.08 + 0.006 / np.tan(np.arctan(0.5)))
    assert second.between == pytest.approx(emerge, abs=1e-3)
    assert near(second.point, [CORDON_X, 0.0, CORDON_Z + sum(emerge) / 2.0], 1.5e-3)
    assert first.moved_m == pytest.approx(0.0, abs=1e-6)


def test_spur_cut_on_a_new_region_is_one_cut_on_the_cane():
    b = Builder()
    cane = b.on_cordon("cane", 0.0, (0.0, 0.2, 1.0), 0.30, 0.009)
    b.nodes(cane, [0.04, 0.10, 0.17])
    plan, region, _ = plan_of(b, cane)
    assert region.new and region.basal_parent == "cordon" and region.spacing_m is None
    assert plan.decision == "spur_cut"
    assert len(plan.cuts) == 1 and plan.cuts[0].role == "kept_cane"
    assert plan.cuts[0].s == pytest.approx(0.135, abs=1e-3)


def test_replacement_cut_on_an_arm():
    b = Builder()
    arm = b.on_cordon("arm", 0.0, UP, 0.12, 0.020)
    cane = b.on(arm, "cane", 0.06, (0.0, 0.55, 1.0), 0.30, 0.011)  # 28.8 deg: vertical
    b.nodes(cane, [0.03, 0.08, 0.14])
    spur = b.on(arm, "spur", 0.11, UP, 0.03, 0.012)
    b.on(spur, "cane", 0.02, (0.0, -0.2, 1.0), 0.2, 0.008)
    plan, region, _ = plan_of(b, arm)
    assert region.basal_cane == cane and region.replacement and region.basal_parent == "arm"
    assert plan.decision == "replacement_cut" and plan.rule == 4
    first, second = plan.cuts
    assert first.organ == cane and first.s == pytest.approx(0.11, abs=1e-3)
    # Half way up the arm between where the cane emerges (0.06 + 0.01 / tan(28.8 deg)) and the spur at its tip.
    assert second.organ == arm and second.s == pytest.approx((0.06 + 0.01 / 0.55 + 0.12) / 2.0, abs=1.5e-3)


def test_ventral_region_gets_a_clean_cut_outside_the_cordon():
    b = Builder()
    spur = b.on_cordon("spur", 0.0, -UP, 0.06, 0.012)
    cane = b.on(spur, "cane", 0.05, (0.0, 0.3, -1.0), 0.2, 0.01)
    b.nodes(cane, [0.03, 0.08])
    plan, region, _ = plan_of(b, spur)
    assert region.location == "ventral" and region.growth == "down"
    assert plan.decision == "clean_cut" and plan.rule == 0
    (cut,) = plan.cuts
    assert cut.role == "clean" and cut.organ == spur
    assert near(cut.point, [CORDON_X, 0.0, CORDON_Z - 0.035], 1.5e-3)  # 25 mm radius + 10 mm offset


def test_region_without_cane_is_left_for_a_person():
    b = Builder()
    spur = b.on_cordon("spur", 0.0, UP, 0.05, 0.012)
    plan, region, _ = plan_of(b, spur)
    assert region.basal_cane is None and region.canes == []
    assert plan.decision == "no_cut" and plan.cuts == []


def test_new_region_too_close_to_its_neighbour_is_removed():
    b = Builder()
    cane = b.on_cordon("cane", 0.0, (0.0, 0.1, 1.0), 0.3, 0.009)
    b.nodes(cane, [0.04, 0.1, 0.16])
    spur = b.on_cordon("spur", 0.05, UP, 0.05, 0.012)
    c2 = b.on(spur, "cane", 0.03, (0.0, 0.4, 1.0), 0.3, 0.01)
    b.nodes(c2, [0.03, 0.09, 0.15])
    plan, region, _ = plan_of(b, cane)
    assert region.spacing_m == pytest.approx(0.05) and region.too_close
    assert plan.decision == "clean_cut" and plan.rule == 2
    # The older neighbour is not new: closeness does not remove it.
    plan2, region2, _ = plan_of(b, spur)
    assert region2.too_close and not region2.new and plan2.decision == "spur_cut"
    # Far enough: the new region is kept.
    far = RulesConfig()
    far.assessment.spacing_threshold_m = 0.04
    assert plan_of(b, cane, far)[0].decision == "spur_cut"


@pytest.mark.parametrize(("lean", "diameter", "why"), [
    ((0.0, 1.0, 1.0), 0.010, "leans 45 deg along the row"),
    ((1.0, 0.0, 1.0), 0.010, "leans 45 deg across the row"),
    ((0.0, 0.5, 1.0), 0.005, "too thin"),
    ((0.0, 0.5, 1.0), 0.020, "too thick"),
])
def test_base_bud_cut_keeps_the_base_buds_and_cuts_the_spur(lean, diameter, why):
    b, ids = spur_region(lean=lean, cane_d=diameter)
    plan, region, g = plan_of(b, ids["spur"])
    assert plan.decision == "base_bud_cut", why
    cane = g.organs[ids["cane"]]
    first = plan.cuts[0]
    assert first.role == "base_bud" and first.organ == ids["cane"]
    assert first.s == pytest.approx((cane.base_s + 0.03) / 2.0, abs=1e-3)  # between the base and node 1
    assert [c.role for c in plan.cuts] == ["base_bud", "parent"] and plan.cuts[1].organ == ids["spur"]
    a, b = parent_span(g, cane)
    second = plan.cuts[1]
    if diameter < 0.02:
        assert second.s == pytest.approx((a + b) / 2.0, abs=2e-3)  # Fig. 5.6's midpoint
    else:  # a 20 mm cane hugs the spur at the midpoint: the cut moves up to where the blades clear it
        assert (a + b) / 2.0 + 1e-3 < second.s < b
        spur = g.organs[ids["spur"]]
        radius = region.vigour_mm / 2000.0
        clear = clearance(cane, second.point, radius) - spur.diameter_at(second.s) / 2.0
        assert clear >= RulesConfig().placement.kept_clearance_m - 1e-4


def test_no_second_cut_where_the_blades_would_cut_into_the_kept_cane_and_the_plan_asks_for_a_second_look() -> None:
    # The 20 mm cane hugs the spur up to where the next cane grows: no point of the span's upper half clears it.
    b, ids = spur_region(lean=(0.0, 0.5, 1.0), cane_d=0.020, second_cane_s=0.052)
    plan, _, _ = plan_of(b, ids["spur"])
    assert plan.decision == "base_bud_cut"
    assert [c.role for c in plan.cuts] == ["base_bud"] and any("kept_clearance_m" in w for w in plan.warnings)
    assert plan.second_look and plan.to_json()["second_look"] is True
    cfg = RulesConfig()
    cfg.placement.second_look_scale = 0.0  # off: the same plan, no second look
    off, _, _ = plan_of(b, ids["spur"], cfg)
    assert [c.role for c in off.cuts] == ["base_bud"] and not off.second_look


def test_a_second_cut_placed_or_left_out_for_another_reason_asks_for_no_second_look() -> None:
    b, ids = spur_region(lean=(0.0, 0.5, 1.0), cane_d=0.020)  # moved up the spur, clear of the kept cane
    placed, _, _ = plan_of(b, ids["spur"])
    assert [c.role for c in placed.cuts] == ["base_bud", "parent"] and not placed.second_look
    b, ids = spur_region(second_cane_s=0.041)  # the span above the kept cane is too short for a second cut
    short, _, _ = plan_of(b, ids["spur"])
    assert [c.role for c in short.cuts] == ["kept_cane"] and not short.second_look
    assert any("min_parent_span_m" in w for w in short.warnings)


@pytest.mark.parametrize("scale", [0.5, 0.99, -1.0, 5.0])
def test_a_second_look_narrower_than_the_scan_or_out_of_range_is_refused_by_name(scale: float) -> None:
    with pytest.raises(ValidationError, match="second_look_scale"):
        PlacementConfig(second_look_scale=scale)


def test_a_second_cut_moved_up_to_clear_the_kept_cane_stays_next_organ_margin_m_below_the_next_organ():
    b, ids = spur_region(lean=(0.0, 0.5, 1.0), cane_d=0.020)  # the 20 mm cane hugs the spur at the midpoint
    plan, _, g = plan_of(b, ids["spur"])
    a, top = parent_span(g, g.organs[ids["cane"]])
    moved = plan.cuts[1].s
    assert (a + top) / 2.0 + 1e-3 < moved < top - 0.004
    cfg = RulesConfig()
    cfg.placement.next_organ_margin_m = top - moved - 0.002  # room enough: the same cut
    assert plan_of(b, ids["spur"], cfg)[0].cuts[1].s == pytest.approx(moved, abs=1e-6)
    cfg.placement.next_organ_margin_m = top - moved + 0.002  # the clearing point is too near the next cane ...
    cfg.placement.next_organ_margin_fallback_m = cfg.placement.next_organ_margin_m  # ... and no fallback
    plan, _, _ = plan_of(b, ids["spur"], cfg)
    assert [c.role for c in plan.cuts] == ["base_bud"] and any("kept_clearance_m" in w for w in plan.warnings)


def test_where_no_point_clears_next_organ_margin_m_below_the_next_organ_the_fallback_margin_is_tried():
    b, ids = spur_region(lean=(0.0, 0.5, 1.0), cane_d=0.020)
    plan, _, g = plan_of(b, ids["spur"])
    a, top = parent_span(g, g.organs[ids["cane"]])
    moved = plan.cuts[1].s  # the first point clearing the kept cane
    assert not any("fallback" in w for w in plan.warnings)
    cfg = RulesConfig()
    cfg.placement.next_organ_margin_m = top - moved + 0.002  # the 5 mm margin's case: nothing clears below it
    cfg.placement.next_organ_margin_fallback_m = top - moved - 0.002  # the fallback leaves room: the same cut
    plan, _, _ = plan_of(b, ids["spur"], cfg)
    assert [c.role for c in plan.cuts] == ["base_bud", "parent"]
    assert plan.cuts[1].s == pytest.approx(moved, abs=1e-6)
    assert top - plan.cuts[1].s >= cfg.placement.next_organ_margin_fallback_m
    assert any("next_organ_margin_fallback_m" in w for w in plan.warnings)
    cfg.placement.next_organ_margin_fallback_m = top - moved + 0.001  # the fallback is too near as well: no cut
    plan, _, _ = plan_of(b, ids["spur"], cfg)
    assert [c.role for c in plan.cuts] == ["base_bud"] and any("kept_clearance_m" in w for w in plan.warnings)
    assert not any("fallback" in w for w in plan.warnings)


def test_the_second_cuts_search_ends_at_next_organ_margin_m_below_the_next_organ_not_a_step_short():
    """The first point clearing the kept cane lies between two of the search's 1 mm steps, and the margin below the
    next organ ends the search just above it: the cut goes at that highest allowed point."""
    b, ids = spur_region(lean=(0.0, 0.5, 1.0), cane_d=0.020)
    g = b.graph()
    cane, spur = g.organs[ids["cane"]], g.organs[ids["spur"]]
    a, top = parent_span(g, cane)
    radius, need = 0.010, RulesConfig().placement.kept_clearance_m
    fine = np.arange(a, top, 1e-5)
    first = next(s for s in fine if clearance(cane, spur.point_at(s), radius) - spur.diameter_at(s) / 2.0 >= need)
    mid = spur.closest(eq45_point(spur.point_at(a), spur.point_at(top), float(np.linalg.norm(spur.point_at(top)
                                                                                               - spur.point_at(a))) / 2.0))[0]
    grid = np.arange(mid + 0.001, top, 0.001)
    above = grid[grid >= first][0]  # the first step point at or above it
    end = first + 0.25 * (above - first)  # the margin ends the search between the two
    assert first < end < above - 1e-5
    q, _, _ = parent_cut_point(spur, cane, a, top, need, radius, below_next=top - end)
    assert q is not None and spur.closest(q)[0] == pytest.approx(end, abs=1e-6)
    assert parent_cut_point(spur, cane, a, top, need, radius, below_next=top - first + 2e-4)[0] is None  # below it
    # The search goes on from there to the fallback margin, which reaches the point: the cut and "fell back".
    q, _, fell_back = parent_cut_point(spur, cane, a, top, need, radius, below_next=top - first + 2e-4,
                                       fallback_below_next=top - end)
    assert fell_back and q is not None and spur.closest(q)[0] == pytest.approx(end, abs=1e-6)
    assert not parent_cut_point(spur, cane, a, top, need, radius, below_next=top - end, fallback_below_next=0.0)[2]


def test_verticality_and_vigour_band_edges():
    b, ids = spur_region(lean=(0.0, np.tan(np.radians(29.0)), 1.0))
    assert plan_of(b, ids["spur"])[0].decision == "spur_cut"
    b, ids = spur_region(lean=(0.0, np.tan(np.radians(31.0)), 1.0))
    assert plan_of(b, ids["spur"])[0].decision == "base_bud_cut"
    cfg = RulesConfig()
    cfg.assessment.vigour_band_mm = (11.0, 18.0)
    b, ids = spur_region(cane_d=0.010)
    assert plan_of(b, ids["spur"], cfg)[0].decision == "base_bud_cut"


def test_verticality_is_measured_on_the_first_verticality_length_m_of_the_cane():
    # Upright for 20 cm above the spur, then bent over along the row for 25 cm (where a frame's top would cut it).
    b = Builder()
    spur = b.on_cordon("spur", 0.0, UP, 0.10, 0.012)
    start = b.organs[spur].point_at(0.03)
    up = start + np.outer(np.linspace(0.0, 0.22, 12), UP)
    over = up[-1] + np.outer(np.linspace(0.02, 0.25, 10), unit(np.array([0.0, 1.0, 0.1])))
    cane = b.add("cane", np.vstack([up, over]), 0.010, spur, 0.03)
    b.nodes(cane, [0.05, 0.1, 0.16])
    plan, region, _ = plan_of(b, spur)
    assert region.vertical and plan.decision == "spur_cut", region.verticality
    cfg = RulesConfig()
    cfg.assessment.verticality_length_m = 0.0  # the thesis' chord, the whole cane: leans 45 deg along the row
    plan, region, _ = plan_of(b, spur, cfg)
    assert not region.vertical and plan.decision == "base_bud_cut", region.verticality


# ---------------------------------------------------------------------------------------------- placement
def test_missing_node_n_plus_1_cuts_d_above_node_n():
    b, ids = spur_region(nodes=(0.03, 0.09))
    plan, _, _ = plan_of(b, ids["spur"])
    assert plan.cuts[0].s == pytest.approx(0.09 + 0.035, abs=1e-3)  # d = cut_above_node_m
    assert any("node 3 not seen" in w for w in plan.warnings)


def test_fewer_nodes_than_count_nodes_cuts_d_above_the_last_and_warns():
    b, ids = spur_region(nodes=(0.03,))
    plan, _, _ = plan_of(b, ids["spur"])
    assert plan.cuts[0].s == pytest.approx(0.03 + 0.035, abs=1e-3)
    assert any("only 1 of 2" in w for w in plan.warnings)


def _seen_except(b: Builder, cane: int, hidden: tuple[float, float]) -> None:
    """Give the cane cloud points on its surface everywhere along it but over ``hidden`` (arc lengths)."""
    c = b.organs[cane]
    ss = [s for s in np.arange(0.0, c.length, 0.003) if not hidden[0] < s < hidden[1]]
    ring = [np.array([0.0, np.cos(a), np.sin(a)]) for a in np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)]
    c.points = np.array([c.point_at(s) + 0.9 * c.radius * np.cross(c.tangent_at(s), r) for s in ss for r in ring])


@pytest.mark.parametrize("decision", ["spur_cut", "base_bud_cut"])
def test_a_first_node_hidden_in_every_view_is_presumed_and_counted(decision):
    # The cane's first node seen is 7.7 cm above its base (0.0134): a node 1 hidden between 2 and 8 cm is presumed.
    b, ids = spur_region(nodes=(0.09, 0.16, 0.24))
    _seen_except(b, ids["cane"], (0.02, 0.08))
    g = b.graph()
    region = next(r for r in assess_regions(g) if r.root == ids["spur"])
    region = replace(region, vertical=decision == "spur_cut", vigour_in_band=True, vigour_mm=10.0)
    cane = g.organs[ids["cane"]]
    plan = plan_cuts(g, region)
    assert plan.decision == decision
    hidden = hidden_first_node(g, cane, RulesConfig().placement)
    assert hidden == pytest.approx((0.02 + cane.base_s + 0.06) / 2.0, abs=2e-3)  # its part within 6 cm of the base
    assert any("presumed hidden" in w for w in plan.warnings)
    if decision == "spur_cut":  # the nodes seen are nodes 2, 3 and 4: the cut between 2 and 3
        assert plan.cuts[0].between == pytest.approx((0.09, 0.16))
    else:  # between the base and the presumed node 1, not the node seen at 9 cm
        assert plan.cuts[0].between == pytest.approx((cane.base_s, hidden))
    # Seen all along, the same node is node 1; so it is with the inference off.
    _seen_except(b, ids["cane"], (0.0, 0.0))
    g = b.graph()
    assert hidden_first_node(g, g.organs[ids["cane"]], RulesConfig().placement) is None
    assert plan_cuts(g, region).cuts[0].between == pytest.approx((0.16, 0.24) if decision == "spur_cut" else
                                                                 (cane.base_s, 0.09))
    _seen_except(b, ids["cane"], (0.02, 0.08))
    cfg = RulesConfig()
    cfg.placement.first_node_within_m = 0.0
    g = b.graph()
    assert not any("presumed" in w for w in plan_cuts(g, region, cfg).warnings)
    cfg.placement.first_node_within_m = 0.08  # the node seen lies within reach of the base: it is node 1
    assert hidden_first_node(g, g.organs[ids["cane"]], cfg.placement) is None
    cfg.placement.first_node_within_m, cfg.placement.hidden_stretch_m = 0.06, 0.07  # the gap is too short to hide it
    assert hidden_first_node(g, g.organs[ids["cane"]], cfg.placement) is None


def test_count_nodes_is_configurable():
    cfg = RulesConfig()
    cfg.placement.count_nodes = 3
    b, ids = spur_region()
    assert plan_of(b, ids["spur"], cfg)[0].cuts[0].s == pytest.approx(0.20, abs=1e-3)


def test_second_cut_skipped_when_the_parent_barely_extends_above_the_kept_cane():
    b, ids = spur_region(second_cane_s=None, spur_length=0.04)
    plan, _, _ = plan_of(b, ids["spur"])
    assert [c.role for c in plan.cuts] == ["kept_cane"]
    assert any("min_parent_span_m" in w for w in plan.warnings)
    b, ids = spur_region(second_cane_s=None, spur_length=0.08)  # 3.8 cm above where the cane emerges: cut half way
    plan, _, _ = plan_of(b, ids["spur"])
    assert [c.role for c in plan.cuts] == ["kept_cane", "parent"] and plan.cuts[1].s == pytest.approx(0.061, abs=1e-3)


def test_a_measured_span_just_short_of_the_minimum_still_gets_the_second_cut():
    # The basal cane leans 45 deg (a base-bud cut) and emerges at s = 0.036: the spur goes on 1.7 cm above it.
    b, ids = spur_region(lean=(0.0, 1.0, 1.0), second_cane_s=None, spur_length=0.053)
    plan, _, _ = plan_of(b, ids["spur"])  # within span_uncertainty_m (5 mm) of min_parent_span_m (2 cm)
    assert [c.role for c in plan.cuts] == ["base_bud", "parent"]
    exact = RulesConfig()  # the expert's: the span is the true one
    exact.placement.span_uncertainty_m = 0.0
    plan, _, _ = plan_of(b, ids["spur"], exact)
    assert [c.role for c in plan.cuts] == ["base_bud"] and any("min_parent_span_m" in w for w in plan.warnings)


def test_a_span_is_measured_no_further_than_the_parents_seen_end():
    # The kept cane emerges at s = 0.042; the next cane is measured to emerge 12 mm above s = 0.06.
    b, ids = spur_region(second_cane_s=0.06, spur_length=0.08)
    plan, _, g = plan_of(b, ids["spur"])
    a, top = parent_span(g, g.organs[ids["cane"]])
    assert top - a == pytest.approx(0.030, abs=2e-3) and top < g.organs[ids["spur"]].length
    assert [c.role for c in plan.cuts] == ["kept_cane", "parent"]  # the span seen whole: 3 cm, the second cut
    assert not plan.second_look
    # The spur seen to 0.055 only: the next cane, measured to emerge past that end, grows from its hidden tip.
    b, ids = spur_region(second_cane_s=0.06, spur_length=0.055)
    plan, _, g = plan_of(b, ids["spur"])
    a, top = parent_span(g, g.organs[ids["cane"]])
    assert top - a >= 0.015 and top > g.organs[ids["spur"]].length  # counted to that emergence, it would be made
    assert [c.role for c in plan.cuts] == ["kept_cane"]
    assert any("as far as it is seen" in w and "min_parent_span_m" in w for w in plan.warnings)
    assert plan.second_look  # the parent's top unresolved: scan wider before leaving the second cut out


def test_designation_order_axis_and_direction():
    b, ids = spur_region()
    g = b.graph()
    region = next(r for r in assess_regions(g) if r.root == ids["spur"])
    plan = plan_cuts(g, region, plant=7, number=3)
    assert [c.designation for c in plan.cuts] == ["7.3.1", "7.3.2"]
    assert [c.order for c in plan.cuts] == [1, 2]
    for c in plan.cuts:
        assert np.linalg.norm(c.axis) == pytest.approx(1.0) and np.linalg.norm(c.direction) == pytest.approx(1.0)
        assert abs(float(c.axis @ c.direction)) < 1e-9
        assert abs(float(c.direction @ g.view)) < 1e-6  # across the organ, in the plane facing the camera
    assert plan.cuts[0].axis == pytest.approx(unit((0.0, 0.5, 1.0)), abs=1e-6)
    assert plan.cuts[1].axis == pytest.approx(UP, abs=1e-6)


def test_eq45_point():
    p1, p2 = np.zeros(3), np.array([0.0, 0.0, 0.1])
    assert eq45_point(p1, p2, 0.05) == pytest.approx([0, 0, 0.05])
    assert eq45_point(p1, p2, 0.0) == pytest.approx(p1)
    assert eq45_point(p1, p2, 0.1) == pytest.approx(p2)
    assert eq45_point(p1, p2, 0.02) == pytest.approx([0, 0, 0.02])


def test_curved_cane_point_is_moved_onto_the_organ():
    b = Builder()
    spur = b.on_cordon("spur", 0.0, UP, 0.06, 0.012)
    origin = b.organs[spur].point_at(0.03)
    t = np.linspace(0.0, 1.0, 61)
    arc = origin + np.column_stack([np.zeros_like(t), 0.125 * t - 0.06 * t**2, 0.25 * t])  # bends back to vertical
    cane = b.add("cane", arc, 0.01, spur, 0.03)
    b.nodes(cane, [0.03, 0.07, 0.17])
    plan, _, g = plan_of(b, spur)
    c = plan.cuts[0]
    assert g.organs[cane].closest(c.point)[1] < 1e-6  # on the axis
    assert c.moved_m > 0.0


# ---------------------------------------------------------------------------------------------- configuration
def test_decision_table_is_configurable():
    cfg = RulesConfig(decision_table=[
        DecisionRow(when=Conditions(growth=["up"], basal_parent=["spur"]), cut="clean_cut", reason="no spurs here"),
        DecisionRow(cut="base_bud_cut"),
    ])
    b, ids = spur_region()
    plan, region, _ = plan_of(b, ids["spur"], cfg)
    assert region.growth == "up" and plan.decision == "clean_cut" and plan.reason == "no spurs here"
    g = b.graph()
    assert decide(assess_regions(g, cfg)[0], cfg)[0] == "clean_cut"


def test_decision_table_must_end_with_a_catch_all_row():
    with pytest.raises(ValidationError, match="last row must have no conditions"):
        RulesConfig(decision_table=[DecisionRow(when=Conditions(location=["ventral"]), cut="clean_cut")])
    with pytest.raises(ValidationError, match="vigour_band_mm"):
        RulesConfig.model_validate({"assessment": {"vigour_band_mm": [18, 7]}})
    with pytest.raises(ValidationError):
        RulesConfig.model_validate({"placement": {"count_nodes": 0}})
    with pytest.raises(ValidationError):
        RulesConfig.model_validate({"vigour": {"from_m": 0.05, "to_m": 0.01}})


def test_every_field_is_documented():
    def walk(model):
        for name, f in type(model).model_fields.items():
            assert f.description, f"{type(model).__name__}.{name} has no description"
            v = getattr(model, name)
            if hasattr(v, "model_fields"):
                walk(v)

    walk(RulesConfig())
