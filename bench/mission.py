"""``vineprune bench mission``: whole-vine missions on procedural vines, ours against the thesis' way."""

from __future__ import annotations

import statistics
import time
from collections import Counter
from typing import Any

from bench.parallel import map_jobs
from mission.config import Config
from mission.sim_mission import build_sim_mission
from mission.summary import build_summary


def _run(cfg: Config, sequential: bool) -> dict:
    c = cfg.model_copy(deep=True)
    c.mission.sequential_cuts = sequential
    runner, sim, log = build_sim_mission(c)
    result = runner.run()
    from mission.evaluation import evaluate_mission

    summary = build_summary(result, sim, evaluate_mission(result, sim, c))
    log.close()
    return summary


def _job(args: tuple[Config, bool]) -> dict:
    return _run(*args)


def bench_mission(vines: int = 10, seed: int = 0, config: Config | None = None, baseline: bool = True,
                  workers: int = 1) -> dict:
    """Run ``vines`` missions (seeds seed+1 ... seed+vines) with thesis-level perception noise; with
    ``baseline``, run each again the thesis' way (back to the detect pose after every cut). ``workers`` > 1
    runs missions side by side in processes (robot times are unchanged; compute times then include the
    machine's contention)."""
    if vines < 1:
        raise ValueError(f"vines: expected at least 1, got {vines}")
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    base = config.model_copy(deep=True) if config is not None else Config()
    base.mission.segmentation_noise = "thesis"
    jobs = []
    for k in range(vines):
        cfg = base.model_copy(deep=True)
        cfg.sim.seed = seed + k + 1
        jobs.append((cfg, True))
        if baseline:
            jobs.append((cfg, False))
    t0 = time.perf_counter()
    done = map_jobs(_job, jobs, workers)
    ours = [r for r, (_, seq) in zip(done, jobs, strict=True) if seq]
    theirs = [r for r, (_, seq) in zip(done, jobs, strict=True) if not seq]
    categories: Counter = Counter()
    for r in ours:
        categories.update(r.get("categories") or {})

    def med(rows: list[dict], key: str) -> float | None:
        vals = [r[key] for r in rows if r.get(key) is not None]
        return round(statistics.median(vals), 3) if vals else None

    rate_rows = [r for r in ours if r.get("correct_rate") is not None]
    scored = sum(r["scored_regions"] for r in rate_rows)
    correct = sum(r["correct_regions"] for r in rate_rows)
    strict = sum(r.get("correct_regions_strict", r["correct_regions"]) for r in rate_rows)
    out: dict[str, Any] = {
        "bench": "mission",
        "vines": vines,
        "completed": sum(r["outcome"] == "completed" for r in ours),  # every region processed, every cut made
        "completed_with_misses": sum(r["outcome"] == "completed_with_misses" for r in ours),
        "regions_per_vine_median": med([{"n": r["regions_detected"]} for r in ours], "n"),
        "robot_time_per_vine_s_median": med(ours, "robot_time_s"),
        "compute_time_per_vine_s_median": med(ours, "compute_time_s"),
        "cycle_time_per_vine_s_median": med(ours, "cycle_time_s"),
        "correct_rate": round(correct / scored, 4) if scored else None,
        # without the expert's tolerance (sim.expert): only the table's own side of every threshold
        "correct_rate_strict": round(strict / scored, 4) if scored else None,
        "scored_regions": scored,
        "categories": dict(categories),
        "cuts_per_vine_median": med([{"n": r["cuts_executed"]} for r in ours], "n"),
        # regions that had a second look / a follow-up scan (each one scan more)
        "second_looks": sum(bool(g.get("second_look")) for r in ours for g in r.get("regions") or []),
        "follow_ups": sum(bool(g.get("follow_up")) for r in ours for g in r.get("regions") or []),
        "collisions": sum(r["collisions"] for r in ours),
        # the jaws' light contacts with wood near a cut (robot.shears.touch): how many, on how many cuts, how deep
        "touches": sum(r.get("touches", 0) for r in ours),
        "cuts_touching": sum((r.get("referee") or {}).get("touch_summary", {}).get("cuts_touching", 0) for r in ours),
        "touch_deepest_mm": max((r.get("touch_deepest_mm", 0.0) for r in ours), default=0.0),
        "touch_rule": "strict" if base.robot.shears.touch.strict else
                      f"{1000 * base.robot.shears.touch.max_depth_m:g} mm",
        "limit_violations": sum(r["limit_violations"] for r in ours),
        "seed": seed,
        "segmenter": base.perception.segmenter.source,
        "workers": workers,
        "wall_s": round(time.perf_counter() - t0, 1),
        "targets": {"robot_time_per_vine_s_median": 120, "correct_rate": 0.90, "collisions": 0, "touch_deepest_mm": 2.0,
                    "limit_violations": 0},
    }
    # why each incomplete region is incomplete, by vine seed
    out["incomplete_causes"] = [f"seed {cfg.sim.seed} region {line}" for r, (cfg, seq) in zip(done, jobs, strict=True)
                                if seq for line in r.get("incomplete_causes") or []]
    # where each referee collision happened, to re-run that vine (``vineprune mission --seed S``)
    out["collision_events"] = [
        {"seed": cfg.sim.seed, "way": "ours" if seq else "baseline", **ev}
        for r, (cfg, seq) in zip(done, jobs, strict=True) for ev in (r.get("referee") or {}).get("collisions", [])]
    if baseline:
        out["baseline_robot_time_per_vine_s_median"] = med(theirs, "robot_time_s")
        out["speedup"] = (round(out["baseline_robot_time_per_vine_s_median"] / out["robot_time_per_vine_s_median"], 3)
                          if out["robot_time_per_vine_s_median"] else None)
        out["baseline_collisions"] = sum(r["collisions"] for r in theirs)
    return out
