"""Scoring a mission on the fake against the simulated vine's expected pruning (thesis Table 5.1)."""

from __future__ import annotations

from collections import Counter

import numpy as np

from sim_hw.expected_cuts import CATEGORIES, expected_regions, score_region


def _pruned(vine, cuts_by_organ: list[tuple[int, float]]):
    v = vine.copy()
    for organ, s in sorted(cuts_by_organ, key=lambda c: -c[1]):
        if organ in v.organs:
            v.cut(organ, s)
    return v


def compare_pruned(actual, expected) -> dict:
    """Which canes are left and how many nodes each keeps: the pruned vine against the expected one."""
    exp = {o.id: len(expected.nodes_of(o.id)) for o in expected.of_kind("cane")}
    act = {o.id: len(actual.nodes_of(o.id)) for o in actual.of_kind("cane")}
    return {
        "canes_expected": len(exp),
        "canes_left": len(act),
        "canes_matching": sum(1 for c, n in exp.items() if act.get(c) == n),
        "canes_kept_too_long": sorted(c for c, n in exp.items() if c in act and act[c] > n),
        "canes_cut_too_short": sorted(c for c, n in exp.items() if c in act and act[c] < n),
        "canes_removed_wrongly": sorted(c for c in exp if c not in act),
        "canes_left_wrongly": sorted(c for c in act if c not in exp),
    }


def match_record(records: dict, plans: dict, origin: np.ndarray, match_m: float):
    """The mission's region for a true region origin (base_link): the nearest planned region by its fused origin
    (the plant graph's, more accurate than the detection's), else the nearest detection, within ``match_m``."""
    def near(where: dict) -> tuple[float, object] | None:
        best = min(((float(np.linalg.norm(p - origin)), rid) for rid, p in where.items()), default=None)
        return best if best is not None and best[0] <= match_m else None

    hit = near({rid: p.region.origin for rid, p in plans.items() if rid in records})
    hit = hit or near({rid: r.origin for rid, r in records.items()})
    return None if hit is None else records[hit[1]]


def evaluate_mission(result, sim, cfg, match_m: float = 0.06) -> dict:
    """Score every true region in reach: the perceived plan (the rules stage's) in the thesis' categories,
    a region counting as correct only when its plan is right *and* every cut was executed; undetected or
    skipped regions are incomplete pruning. Also compares the pruned vine with the expected pruned vine."""
    original = sim.vine if getattr(sim, "original_vine", None) is None else sim.original_vine
    rules = cfg.rules
    expected = expected_regions(original, sim.world.T_world_base, rules)
    plans = getattr(getattr(result, "rules", None), "plans", None) or getattr(sim, "rules_plans", {})
    records = {r.id: r for r in result.record.regions}
    Tb = np.linalg.inv(sim.world.T_world_base)
    counts: Counter = Counter()
    per_region = []
    scored = 0
    for exp in expected:
        origin = (Tb @ np.append(exp.truth.origin, 1.0))[:3]
        if np.linalg.norm(origin) > cfg.mission.max_region_distance_m:
            continue
        scored += 1
        rec = match_record(records, plans, origin, match_m)
        plan = plans.get(rec.id) if rec is not None else None
        category, details = score_region(exp, plan, original, sim.world.T_world_base)
        if category == "correct_cut" and rec is not None and any(c.status != "executed" for c in rec.cuts):
            category = "incomplete_pruning"
        counts[category] += 1
        per_region.append({"expected_region": exp.index, "expected_decision": exp.decision,
                           "detected_region": None if rec is None else rec.id,
                           "decision": None if plan is None else plan.decision, "category": category})
    exp_cuts = [(c.organ, c.s) for e in expected for c in e.plans[0].cuts]
    return {
        "scored_regions": scored,
        "correct_regions": counts["correct_cut"],
        "correct_rate": round(counts["correct_cut"] / scored, 4) if scored else None,
        "categories": {c: counts[c] for c in CATEGORIES},
        "expected_vs_mission": per_region,
        "pruned_vine": compare_pruned(sim.vine, _pruned(original, exp_cuts)),
    }
