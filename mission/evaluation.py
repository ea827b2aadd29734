"""Scoring a mission on the fake against the simulated vine's expected pruning (thesis Table 5.1)."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np

from sim_hw.expected_cuts import CATEGORIES, expected_regions, score_region, stated_regions, strict_category
from sim_hw.world import CutEvent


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


CLOSE_MATCH_M = 0.01  # a close of the shears this near where a cut's plan put the blades is that cut's


def shears_closes(rec, sim, used: set[int]) -> dict[str, CutEvent | None]:
    """For each executed cut of a region record, the referee's close of the shears that made it (``world.cuts``): the
    last close, not yet claimed by another cut, within ``CLOSE_MATCH_M`` of where its plan put the blades; None where
    no close lies there. ``used`` collects the claimed closes' indices."""
    T = sim.world.T_world_base
    out: dict[str, CutEvent | None] = {}
    for c in rec.cuts:
        closed_at = c.cut.closes_at
        if c.status != "executed" or closed_at is None:
            continue
        at = (T @ np.append(closed_at, 1.0))[:3]
        near = [k for k, ev in enumerate(sim.world.cuts)
                if k not in used and float(np.linalg.norm(ev.tcp_world - at)) <= CLOSE_MATCH_M]
        out[c.designation] = sim.world.cuts[near[-1]] if near else None
        if near:
            used.add(near[-1])
    return out


def _as_closed(plan, closes: dict[str, CutEvent | None], T_world_base: np.ndarray):
    """The plan with each executed cut's point moved to where the referee saw the blades close (base_link): the
    scoring judges what the shears did, not the planned point."""
    if plan is None:
        return None
    Tb = np.linalg.inv(T_world_base)
    cuts = [replace(c, point=(Tb @ np.append(ev.tcp_world, 1.0))[:3]) if (ev := closes.get(c.designation)) is not None
            else c for c in plan.cuts]
    return replace(plan, cuts=cuts)


def incomplete_cause(rec, plan, closes: dict[str, CutEvent | None]) -> str | None:
    """Why a region's pruning is incomplete, in the operator's words; None when every cut of its plan was executed
    and severed its organ. Not detected; no plan (the region's status); a cut missed (its reason: no pose in the
    window, planning failed with the planner's reason, a jam, skipped after N attempts); a close that cut nothing
    (the referee's outcome: glance, nothing, wire, too thick)."""
    if rec is None:
        return "not detected"
    if plan is None:
        return f"no plan ({rec.status}{': ' + rec.reason if rec.reason else ''})"
    for c in rec.cuts:
        if c.status != "executed":
            break  # the record names it (RegionRecord.unfinished)
        ev = closes.get(c.designation)
        if ev is None:
            return f"{c.designation}: no close of the shears where its plan put the blades"
        if ev.outcome != "cut":
            return f"{c.designation}: the shears closed but {ev.outcome}"
    return rec.unfinished()  # a cut not executed, or the region left before its pruning was finished


def evaluate_mission(result, sim, cfg, match_m: float = 0.06) -> dict:
    """Score every true region in reach in the thesis' categories by what the shears did: the perceived plan (the rules
    stage's) with each executed cut where the referee saw the blades close, a region counting as correct only when
    that is right *and* every cut was executed and severed its organ (a glance, or a close on nothing, is no cut);
    undetected or skipped regions are incomplete pruning, each incomplete region with its cause. Also compares the
    pruned vine with the expected pruned vine."""
    original = sim.vine if getattr(sim, "original_vine", None) is None else sim.original_vine
    rules = cfg.rules
    expected = expected_regions(original, sim.world.T_world_base, rules, overrides=stated_regions(cfg.sim.vine, original),
                                expert=cfg.sim.expert)
    plans = getattr(getattr(result, "rules", None), "plans", None) or getattr(sim, "rules_plans", {})
    records = {r.id: r for r in result.record.regions}
    Tb = np.linalg.inv(sim.world.T_world_base)
    counts: Counter = Counter()
    per_region = []
    scored = strict_ok = 0
    used: set[int] = set()
    for exp in expected:
        origin = (Tb @ np.append(exp.truth.origin, 1.0))[:3]
        if np.linalg.norm(origin) > cfg.mission.max_region_distance_m:
            continue
        scored += 1
        rec = match_record(records, plans, origin, match_m)
        plan = plans.get(rec.id) if rec is not None else None
        closes = shears_closes(rec, sim, used) if rec is not None else {}
        closed = _as_closed(plan, closes, sim.world.T_world_base)
        category, details = score_region(exp, closed, original, sim.world.T_world_base)
        cause = incomplete_cause(rec, plan, closes)
        if category == "correct_cut" and cause is not None:
            category = "incomplete_pruning"
        strict_ok += category == "correct_cut" and strict_category(exp, closed, original, sim.world.T_world_base,
                                                                   category) == "correct_cut"
        row = {"expected_region": exp.index, "expected_decision": exp.decision,
               "detected_region": None if rec is None else rec.id,
               "decision": None if plan is None else plan.decision, "category": category}
        if category == "incomplete_pruning":
            row["cause"] = cause or "the plan is incomplete (a cut the expert makes is missing)"
        counts[category] += 1
        per_region.append(row)
    exp_cuts = [(c.organ, c.s) for e in expected for c in e.plans[0].cuts]
    return {
        "scored_regions": scored,
        "correct_regions": counts["correct_cut"],
        "correct_rate": round(counts["correct_cut"] / scored, 4) if scored else None,
        "correct_regions_strict": strict_ok,
        "categories": {c: counts[c] for c in CATEGORIES},
        "expected_vs_mission": per_region,
        "incomplete_causes": [f"{r['expected_region']}: {r['cause']}" for r in per_region if "cause" in r],
        "pruned_vine": compare_pruned(sim.vine, _pruned(original, exp_cuts)),
    }
