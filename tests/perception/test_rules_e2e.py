"""The expected cuts of simulated vines, the YAML ``regions:`` statements, and the rules stage end to end on a
rendered, fused scan (low resolution to stay fast)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from bench.eval_rules import (
    eval_rules,
    eval_rules_seeds,
    evaluate_vine,
    parse_seeds,
    scan,
    sim_for,
    summarise,
    summarise_set,
    wilson_ci95,
)
from perception.config import FusionConfig
from perception.fusion import fuse_views
from perception.rules import RegionNotFoundError, plan_region
from perception.rules_config import RulesConfig
from sim_hw.config import SimConfig
from sim_hw.expected_cuts import (
    CATEGORIES,
    buried_nodes,
    expected_for_file,
    expected_regions,
    read_regions,
    score_region,
    truth_graph,
)
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.vine import VineError
from sim_hw.vine_yaml import load_vine_file, vine_from_dict
from sim_hw.world import base_transform

VINE = Path(__file__).resolve().parents[2] / "examples" / "vines" / "two_regions.yaml"
T_WB = base_transform(SimConfig().base)


def to_base(p: np.ndarray) -> np.ndarray:
    T = np.linalg.inv(T_WB)
    return np.asarray(p) @ T[:3, :3].T + T[:3, 3]


# ---------------------------------------------------------------------------------------------- expected cuts
def test_expected_cuts_of_the_two_region_vine():
    vine = load_vine_file(VINE)
    spur, new = expected_for_file(VINE, vine, T_WB)
    assert spur.root == 2 and spur.decision == "spur_cut" and spur.source == "table"
    plan = spur.plans[0]
    assert plan.region.basal_cane == 3 and plan.region.vertical and plan.region.vigour_in_band
    first = plan.cuts[0]
    assert first.role == "kept_cane" and first.organ == 3 and first.designation == "1.1.1"
    assert first.between == pytest.approx((0.09, 0.16))  # node 2 and node 3 of cane 3 (YAML at_m)
    assert np.linalg.norm(first.point - to_base(vine.organs[3].points[0])) > 0.05
    assert new.root == 11 and new.decision == "spur_cut" and [c.organ for c in new.plans[0].cuts] == [11]
    assert new.plans[0].region.new and new.plans[0].region.spacing_m == pytest.approx(0.25, abs=0.01)


def test_yaml_regions_override_the_derived_decision():
    data = yaml.safe_load(VINE.read_text())
    data["regions"] = [{"root": 11, "decision": "clean_cut", "note": "the expert removes it"},
                       {"root": 2, "basal_cane": 8, "cuts": [{"organ": 8, "at_m": 0.075, "between_m": [0.04, 0.11]}]}]
    vine = vine_from_dict(data)
    stated = read_regions(data, vine)
    spur, new = expected_regions(vine, T_WB, overrides=stated)
    assert new.decision == "clean_cut" and new.source == "yaml" and new.plans[0].cuts[0].role == "clean"
    assert spur.plans[0].region.basal_cane == 8
    (cut,) = spur.plans[0].cuts
    assert cut.organ == 8 and cut.s == pytest.approx(0.075) and cut.between == (0.04, 0.11)


@pytest.mark.parametrize(("entry", "msg"), [
    ({"root": 3}, r"regions\[0\]\.root: 3 is not the id of a region root"),
    ({"root": 2, "decision": "prune"}, r"regions\[0\]\.decision: expected one of"),
    ({"root": 2, "basal_cane": 11}, r"regions\[0\]\.basal_cane: 11 is not a cane of region 2"),
    ({"root": 2, "cuts": [{"organ": 4, "at_m": 0.01}]}, r"cuts\[0\]\.organ: 4 is not an arm, spur or cane"),
    ({"root": 2, "cuts": [{"organ": 3, "at_m": 2.0}]}, r"cuts\[0\]\.at_m: expected an arc length in \[0, "),
    ({"root": 2, "cuts": [{"organ": 3, "at_m": 0.1, "between_m": [0.2, 0.3]}]}, r"between_m: expected \[lo, hi\]"),
    ({"root": 2, "colour": "red"}, r"unknown key\(s\) \['colour'\]"),
])
def test_yaml_region_statements_are_validated(entry, msg):
    data = yaml.safe_load(VINE.read_text())
    vine = vine_from_dict(data)
    data["regions"] = [entry]
    with pytest.raises(VineError, match=msg):
        read_regions(data, vine, "two_regions")


def test_procedural_vines_have_an_expected_decision_for_every_region():
    vine = generate_vine(SimConfig().procedural, 3)
    exp = expected_regions(vine, T_WB)
    assert len(exp) == len(vine.region_roots())
    for e in exp:
        for plan in e.plans:
            assert plan.decision in ("clean_cut", "base_bud_cut", "spur_cut", "replacement_cut", "no_cut")
            if plan.decision != "no_cut":
                assert plan.cuts and plan.cuts[0].role in ("kept_cane", "base_bud", "clean")
                assert [c.designation for c in plan.cuts] == [f"1.{e.index + 1}.{k + 1}" for k in range(len(plan.cuts))]
    g = truth_graph(vine, T_WB)
    assert not set(g.organs) & buried_nodes(vine)


def test_scoring_categories():
    vine = load_vine_file(VINE)
    spur, new = expected_regions(vine, T_WB)
    assert score_region(spur, spur.plans[0], vine, T_WB)[0] == "correct_cut"
    assert score_region(spur, None, vine, T_WB)[0] == "incomplete_pruning"
    other = expected_regions(vine, T_WB, overrides={2: {"decision": "base_bud_cut"}})[0].plans[0]
    assert score_region(spur, other, vine, T_WB)[0] == "incorrect_case"
    # Canes 3 and 8 both emerge at the spur's tip (a tie: either may be kept); a cut on cane 11 keeps neither.
    assert [p.region.basal_cane for p in spur.plans] == [3, 8]
    wrong_cane = copy.deepcopy(spur.plans[0])
    wrong_cane.cuts[0].point = to_base(vine.organs[11].points[1])
    assert score_region(spur, wrong_cane, vine, T_WB)[0] == "incorrect_cane"
    missing_second = copy.deepcopy(spur.plans[0])
    missing_second.cuts = missing_second.cuts[:1] + [copy.deepcopy(missing_second.cuts[0])]
    missing_second.cuts[1].point = to_base(vine.organs[2].points[0])  # a second cut at the spur's foot
    assert score_region(spur, missing_second, vine, T_WB)[0] == "incomplete_pruning"
    longer = RulesConfig()
    longer.placement.count_nodes = 3
    too_long = expected_regions(vine, T_WB, longer)[0].plans[0]
    assert score_region(spur, too_long, vine, T_WB)[0] == "incorrect_length"
    assert set(CATEGORIES) == {"correct_cut", "incorrect_length", "incorrect_cane", "incorrect_case", "incomplete_pruning"}


def test_a_kept_cane_with_no_node_above_the_last_kept_one_is_cut_anywhere_near_the_experts_point_above_it():
    vine = load_vine_file(VINE)
    four = RulesConfig()
    four.placement.count_nodes = 4  # cane 3 has 4 nodes: the expert cuts d (35 mm) above node 4, at s = 0.275
    spur = expected_regions(vine, T_WB, four)[0]
    first = spur.plans[0].cuts[0]
    assert first.s == pytest.approx(0.275, abs=1e-3)
    assert first.between == pytest.approx((0.24, vine.organs[3].length))  # above node 4: there is no node 5
    higher = copy.deepcopy(spur.plans[0])
    cane = truth_graph(vine, T_WB).organs[3]
    higher.cuts[0].point = cane.point_at(0.281)  # 6 mm above the expert's point, still on the cane and in tolerance
    assert score_region(spur, higher, vine, T_WB)[0] == "correct_cut"
    higher.cuts[0].point = cane.point_at(0.290)  # 15 mm above: out of tolerance
    assert score_region(spur, higher, vine, T_WB)[0] == "incorrect_length"


def test_the_expected_cuts_import_nothing_from_the_rules_under_test():
    import subprocess
    import sys

    code = ("import sys, sim_hw.expected_cuts, sim_hw.expert; "
            "print(sorted(m for m in sys.modules if m in ('perception.rules', 'perception.rules_stage')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[2])
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_bug_in_the_rules_placement_is_graded_against_the_experts_own_cuts(monkeypatch):
    import perception.rules as rules

    vine = load_vine_file(VINE)
    spur = expected_for_file(VINE, vine, T_WB)[0]
    graph = truth_graph(vine, T_WB)
    plan = rules.plan_cuts(graph, spur.plans[0].region, RulesConfig())
    assert score_region(spur, plan, vine, T_WB)[0] == "correct_cut"  # the rules on the truth agree with the expert
    # the rules' eq. 4.5 broken: every cut at its lower point (on node N, not half way to node N + 1)
    monkeypatch.setattr(rules, "eq45_point", lambda p1, p2, d: np.asarray(p1, float).copy())
    bugged = rules.plan_cuts(graph, spur.plans[0].region, RulesConfig())
    again = expected_for_file(VINE, vine, T_WB)[0]
    assert [c.s for c in again.plans[0].cuts] == [c.s for c in spur.plans[0].cuts]  # the expert is not moved by it
    assert score_region(again, bugged, vine, T_WB)[0] == "incorrect_length"


# ---------------------------------------------------------------------------------------------- end to end
def low_res_sim() -> SimConfig:
    sim = sim_for("perfect")
    sim.camera.width, sim.camera.height = 424, 240
    return sim


def test_rules_stage_on_a_rendered_scan_of_the_two_region_vine():
    sim = low_res_sim()
    vine = load_vine_file(VINE)
    K = intrinsics_from_config(sim.camera)
    renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
    segmenter = OracleSegmenter("perfect", seed=1)
    rng = np.random.default_rng(0)
    results = []
    for exp in expected_regions(vine, T_WB):
        target = exp.truth.origin + np.array([0.0, 0.0, 0.10])
        frames, instances = scan(vine, renderer, target, T_WB, K, sim, segmenter, rng)
        fusion = fuse_views(frames, instances, FusionConfig())
        plan = plan_region(fusion, to_base(target), number=exp.index + 1, frames=frames, instances_per_frame=instances)
        results.append(score_region(exp, plan, vine, T_WB)[0])
        assert plan.region.root_class == vine.organs[exp.root].kind
        assert plan.region.vigour_mm == pytest.approx(exp.plans[0].region.vigour_mm, abs=1.0)
        assert plan.region.vigour_estimator == "mask_width"
        with pytest.raises(RegionNotFoundError):
            plan_region(fusion, to_base(target + np.array([0.6, 0.0, 0.0])))
    assert results == ["correct_cut", "correct_cut"]


def test_the_summary_gives_the_verticality_errors_over_the_regions_that_kept_the_experts_cane():
    def record(category: str, perceived: list[float] | None, expert: list[float]) -> dict:
        details = {} if perceived is None else {"verticality": [perceived, expert]}
        return {"category": category, "expected": "spur_cut", "vigour_mm": None, "vigour_true_mm": None,
                "vigour_baseline_mm": None, "error": None, "details": details}

    records = [record("correct_cut", [0.10, 0.20], [0.11, 0.25]), record("incorrect_length", [0.30, 0.00], [0.33, 0.01]),
               record("correct_cut", [0.50, 0.40], [0.45, 0.40]), record("incorrect_cane", [0.90, 0.90], [0.10, 0.10]),
               record("incomplete_pruning", None, [0.2, 0.2])]
    res = summarise(records, 1, 0, "perfect", SimConfig(), 1.0)
    assert res["verticality_regions"] == 3  # the wrong cane's ratios and the unplanned region left out
    assert res["verticality_median_error"] == pytest.approx([0.03, 0.01])
    assert summarise(records[3:], 1, 0, "perfect", SimConfig(), 1.0)["verticality_median_error"] is None


@pytest.mark.slow
def test_eval_rules_json():
    sim = low_res_sim()
    records: list = []
    res = eval_rules(vines=1, seed=2, noise="perfect", sim=sim, workers=1, records=records)
    for key in ("regions", "correct_rate", "counts", "thickness_mae_mm", "thickness_mae_mm_baseline",
                "verticality_median_error"):
        assert key in res
    assert res["regions"] == len(records) == len(generate_vine(SimConfig().procedural, 2000).region_roots())
    assert sum(res["counts"].values()) == res["regions"] and set(res["counts"]) == set(CATEGORIES)
    assert res["correct_rate"] == pytest.approx(res["counts"]["correct_cut"] / res["regions"])
    assert (res["width"], res["height"], res["noise"]) == (424, 240, "perfect")
    # One region again, as the diagnosis scripts ask for it: the same scan and plan as in the whole run.
    keep: list = []
    again = evaluate_vine(0, 2, "perfect", sim, regions={1}, keep=keep)
    assert [r.region for r in again] == [1] and len(keep) == 1
    first, one = next(r for r in records if r["region"] == 1), again[0].to_json()
    assert {k: v for k, v in one.items() if k != "seconds"} == {k: v for k, v in first.items() if k != "seconds"}
    exp, plan, graph = keep[0]
    assert exp.index == 1 and (plan is None) == (first["decision"] is None)
    assert plan is None or graph is not None and plan.region.root in graph.organs
    with pytest.raises(ValueError, match="noise"):
        eval_rules(vines=1, noise="fog")
    # Several seeds side by side: each seed's summary is its own run's, its records carry it, the sets sum them.
    both: list = []
    many = eval_rules_seeds([2, 9], vines=1, noise="perfect", sim=sim, workers=1, records=both)
    two = many["per_seed"][0]
    assert (two["seed"], two["set"], many["per_seed"][1]["set"]) == (2, "validation", "other")
    assert {k: two[k] for k in ("regions", "counts", "correct_rate", "thickness_mae_mm")} == \
        {k: res[k] for k in ("regions", "counts", "correct_rate", "thickness_mae_mm")}
    assert [{k: v for k, v in r.items() if k not in ("seconds", "seed")} for r in both if r["seed"] == 2] == \
        [{k: v for k, v in r.items() if k != "seconds"} for r in records]
    assert set(many["sets"]) == {"validation", "other"} and many["sets"]["validation"]["regions"] == res["regions"]


def test_seeds_parse_from_ranges_lists_and_named_sets() -> None:
    assert parse_seeds("2-6") == [2, 3, 4, 5, 6] and parse_seeds("0,1,4") == [0, 1, 4]
    assert parse_seeds("0-1, 5, 1") == [0, 1, 5] and parse_seeds("validation") == [2, 3, 4, 5, 6]
    assert parse_seeds("development") == [0, 1] and parse_seeds("all") == list(range(7))
    for bad in ("6-2", "two", "", "-1", "1-x"):
        with pytest.raises(ValueError, match="seeds"):
            parse_seeds(bad)


def test_a_rate_comes_with_its_wilson_interval() -> None:
    assert wilson_ci95(8, 10) == pytest.approx([0.4902, 0.9433], abs=1e-4)
    assert wilson_ci95(0, 0) is None and wilson_ci95(10, 10)[1] == 1.0


def _seed_summary(seed: int, correct: int, regions: int, mae: float) -> dict:
    return {"seed": seed, "regions": regions, "correct_rate": round(correct / regions, 4), "thickness_mae_mm": mae,
            "counts": {"correct_cut": correct}}


def test_a_set_of_seeds_meets_its_targets_only_when_every_seed_and_the_mean_do() -> None:
    good = [_seed_summary(2, 99, 100, 0.3), _seed_summary(3, 98, 100, 0.3)]
    st = summarise_set(good, "perfect")
    assert st["mean_correct_rate"] == 0.985 and (st["worst_correct_rate"], st["worst_seed"]) == (0.98, 3)
    assert st["pooled_correct_rate"] == 0.985 and st["targets_met"]
    one_low = good + [_seed_summary(4, 97, 100, 0.3)]
    assert not summarise_set(one_low, "perfect")["targets_met"]  # the mean 0.98 and seed 4 below 0.98
    thesis = [_seed_summary(2, 92, 100, 0.45), _seed_summary(3, 90, 100, 0.4)]
    assert summarise_set(thesis, "thesis")["targets_met"]  # every seed >= 0.85, mean 0.91, MAE 0.425 mm
    thick = [_seed_summary(2, 92, 100, 0.7), _seed_summary(3, 90, 100, 0.4)]
    assert not summarise_set(thick, "thesis")["targets_met"]  # MAE 0.55 mm
