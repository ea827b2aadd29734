"""Why a mission's regions are not correct: every scored region with its category and what happened to its cuts.

Runs the missions the mission benchmark runs (seeds seed+1 ... seed+vines, thesis-level segmentation noise, our
way only) and prints one line per true region in reach: the category, the expected and perceived decision, the
plan's own score before execution (a region whose plan was right but a cut was not executed counts as incomplete),
what a follow-up scan changed, if one was made, and each cut's status and reason. The closing lines count the
incomplete regions by cause.

    .venv/bin/python -m bench.diagnostics.mission_regions --vines 10 --seed 0 --workers 2
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from bench.parallel import map_jobs
from mission.config import load_config
from mission.evaluation import match_record
from mission.sim_mission import build_sim_mission
from sim_hw.expected_cuts import expected_regions, score_region


def _cause(plan_category: str, rec) -> str:
    """Why an incomplete region is incomplete (a short label)."""
    if rec is None:
        return "not detected"
    if rec.status in ("skipped", "unreachable", "no_cut"):
        return f"region {rec.status}: {(rec.last_failure or rec.reason)[:60]}"
    if plan_category != "correct_cut":
        return f"plan {plan_category}"
    missed = [c for c in rec.cuts if c.status != "executed"]
    return "cut " + ", ".join(f"{c.status}: {c.reason[:60]}" for c in missed)


def _one(args: tuple[str | None, int]) -> list[dict]:
    config, seed = args
    cfg = load_config(config)
    cfg.sim.seed = seed
    cfg.mission.segmentation_noise = "thesis"
    runner, sim, log = build_sim_mission(cfg)
    result = runner.run()
    log.close()
    original = sim.original_vine if sim.original_vine is not None else sim.vine
    T = sim.world.T_world_base
    plans = getattr(getattr(result, "rules", None), "plans", None) or getattr(sim, "rules_plans", {})
    records = {r.id: r for r in result.record.regions}
    Tb = np.linalg.inv(T)
    rows = []
    for exp in expected_regions(original, T, cfg.rules):
        origin = (Tb @ np.append(exp.truth.origin, 1.0))[:3]
        if np.linalg.norm(origin) > cfg.mission.max_region_distance_m:
            continue
        rec = match_record(records, plans, origin, 0.06)
        plan = plans.get(rec.id) if rec is not None else None
        plan_cat, _ = score_region(exp, plan, original, T)
        cat = plan_cat
        if cat == "correct_cut" and rec is not None and any(c.status != "executed" for c in rec.cuts):
            cat = "incomplete_pruning"
        rows.append({"seed": seed, "region": exp.index, "category": cat, "plan_category": plan_cat,
                     "expected": exp.decision, "decision": None if plan is None else plan.decision,
                     "cause": _cause(plan_cat, rec) if cat == "incomplete_pruning" else "",
                     "follow_up": "" if rec is None else rec.follow_up,
                     "cuts": [] if rec is None else [(c.designation, c.status, c.reason[:70]) for c in rec.cuts]})
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vines", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--config", default=None, help="a config file, as `vineprune mission --config` takes")
    a = ap.parse_args(argv)
    done = map_jobs(_one, [(a.config, a.seed + k + 1) for k in range(a.vines)], a.workers)
    cats: Counter = Counter()
    causes: Counter = Counter()
    for rows in done:
        for r in rows:
            cats[r["category"]] += 1
            print(f"seed {r['seed']} region {r['region']}: {r['category']} (plan {r['plan_category']}; expected "
                  f"{r['expected']}, decided {r['decision']}) {r['cause']}")
            if r["follow_up"]:
                print(f"    follow-up: {r['follow_up'][:110]}")
            for c in r["cuts"]:
                print(f"    {c[0]} {c[1]} {c[2]}")
            if r["cause"]:
                causes[r["cause"].split(":")[0]] += 1
    print("categories:", dict(cats))
    print("incomplete by cause:", dict(causes))


if __name__ == "__main__":
    main()
