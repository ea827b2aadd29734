"""The simulated expert's tolerance (``sim.expert``): where a true measurement lies within it of a decision-table
threshold, the decision the other side of it is right too; the strict score keeps only the table's own side."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from perception.rules_config import AssessmentConfig, RulesConfig
from sim_hw.config import ExpertConfig, SimConfig
from sim_hw.expected_cuts import expected_regions, score_region, strict_category
from sim_hw.expert import readings_within
from sim_hw.procedural import generate_vine
from sim_hw.vine_yaml import load_vine_file
from sim_hw.world import base_transform

VINE = Path(__file__).resolve().parents[2] / "examples" / "vines" / "two_regions.yaml"
T_WB = base_transform(SimConfig().base)


def _spur(rules: RulesConfig | None = None, expert: ExpertConfig | None = None):
    vine = load_vine_file(VINE)
    return vine, expected_regions(vine, T_WB, rules, expert=expert)[0]


def test_a_vigour_within_the_tolerance_of_the_bands_edge_makes_the_other_decision_right_too():
    vine, spur = _spur()
    v = spur.plans[0].region.vigour_mm
    assert spur.decision == "spur_cut" and not any(spur.within)  # far from every threshold: one way only
    rules = RulesConfig()
    rules.assessment.vigour_band_mm = (v - 0.1, 18.0)  # the true vigour 0.1 mm inside the band's lower edge
    _, near = _spur(rules)
    alt = [k for k, w in enumerate(near.within) if w]
    assert near.decision == "spur_cut" and [near.plans[k].decision for k in alt] == ["base_bud_cut"]
    assert "vigour" in near.within[alt[0]][0] and "band's edge" in near.within[alt[0]][0]
    base_bud = near.plans[alt[0]]
    assert base_bud.cuts[0].role == "base_bud"
    category, details = score_region(near, base_bud, vine, T_WB)
    assert category == "correct_cut" and details["alternative"] == alt[0] and details["within_tolerance"]
    assert score_region(near, base_bud, vine, T_WB, strict=True)[0] == "incorrect_case"
    assert strict_category(near, base_bud, vine, T_WB, category) == "incorrect_case"
    assert strict_category(spur, base_bud, vine, T_WB, "incorrect_case") == "incorrect_case"  # no tolerance plan
    assert score_region(near, near.plans[0], vine, T_WB, strict=True)[0] == "correct_cut"
    # an exact expert, or a vigour 0.5 mm inside the edge: the table's side alone
    assert not any(_spur(rules, ExpertConfig(vigour_tolerance_mm=0.0))[1].within)
    rules.assessment.vigour_band_mm = (v - 0.5, 18.0)
    assert not any(_spur(rules)[1].within)


def test_a_verticality_angle_within_the_tolerance_of_its_alpha_reads_either_way():
    _, spur = _spur()
    region = spur.plans[0].region
    lateral = float(np.degrees(np.arctan(region.verticality[0])))
    a = AssessmentConfig(alpha_lateral_deg=lateral - 0.5)  # the cane leans 0.5 deg past alpha: not vertical
    off = dataclasses.replace(region, vertical=False)
    (read,) = readings_within(off, a, ExpertConfig())
    assert read[0].vertical is True and "lateral" in read[1][0]
    assert readings_within(off, a, ExpertConfig(angle_tolerance_deg=0.4)) == []
    a = AssessmentConfig(alpha_lateral_deg=lateral + 0.5)  # 0.5 deg inside: vertical, could be read leaning
    (read,) = readings_within(region, a, ExpertConfig())
    assert read[0].vertical is False


def test_readings_within_combines_every_assessment_near_its_threshold():
    _, spur = _spur()
    region = dataclasses.replace(spur.plans[0].region, spacing_m=0.076, too_close=False, new=True)
    v = region.vigour_mm
    a = AssessmentConfig(vigour_band_mm=(v - 0.2, 18.0), spacing_threshold_m=0.075)
    reads = readings_within(region, a, ExpertConfig())
    flips = sorted((r.vigour_in_band, r.too_close) for r, _ in reads)
    assert flips == [(False, False), (False, True), (True, True)]  # each alone and both together
    assert all(len(why) == (2 if (not r.vigour_in_band and r.too_close) else 1) for r, why in reads)


def test_a_second_cut_on_a_span_just_above_the_minimum_may_be_made_or_not():
    vine, first = next((v, e) for v in (generate_vine(SimConfig().procedural, k) for k in range(20))
                       for e in expected_regions(v, T_WB) if any(c.role == "parent" for c in e.plans[0].cuts))
    parent = next(c for c in first.plans[0].cuts if c.role == "parent")
    span = max(parent.between) - min(parent.between)
    rules = RulesConfig()
    rules.placement.min_parent_span_m = span - 0.001  # the true span 1 mm above the minimum
    near = next(e for e in expected_regions(vine, T_WB, rules) if e.index == first.index)
    assert [c.role for c in near.plans[0].cuts][1:] == ["parent"]
    without = copy.deepcopy(near.plans[0])
    without.cuts = without.cuts[:1]
    category, details = score_region(near, without, vine, T_WB)
    assert category == "correct_cut" and "second cut" in details["within_tolerance"][-1]
    assert score_region(near, near.plans[0], vine, T_WB)[0] == "correct_cut"  # made: right too
    assert score_region(near, without, vine, T_WB, strict=True)[0] == "incomplete_pruning"
    rules.placement.min_parent_span_m = span - 0.004  # 4 mm above: the expert makes it
    far = next(e for e in expected_regions(vine, T_WB, rules) if e.index == first.index)
    assert score_region(far, without, vine, T_WB)[0] == "incomplete_pruning"


@pytest.mark.parametrize("field", ["vigour_tolerance_mm", "angle_tolerance_deg", "spacing_tolerance_m",
                                   "span_tolerance_m"])
def test_the_experts_tolerances_are_validated(field):
    with pytest.raises(ValueError, match=field):
        ExpertConfig(**{field: -1.0})
