"""The rules evaluation: scan, fusion, plant graph and rules on every region of procedural vines, scored against
the expert's expected cuts in the thesis' categories (Table 5.1).

``eval_rules(vines, seed, noise) -> dict`` walks ``vines`` procedural vines (vine seeds ``seed * 1000 + k``). For
every pruning region of a vine it:

1. renders the thesis' square scan (``sim_hw.scan_views``: 12 views, yaw +-10 deg, pitch +-5 deg, 0.30 m from a
   target ``target_above_m`` = 0.10 m above the region's origin, so that the count nodes N and N + 1 of the basal
   cane are in view) at 848x480 (``SimConfig.camera``), with the D405 depth noise on for ``thesis`` and off for
   ``perfect``, and segments each view with the oracle segmenter at the same preset (``perfect``: the true masks;
   ``thesis``: thesis Tables 4.4 / 4.7), or with the organ network (``segmenter``: ``model:FILE``); the arm's
   poses are exact unless ``pose_error_mm`` / ``pose_error_deg``;
2. fuses the views (``perception.fusion.fuse_views``, default ``FusionConfig``), builds the plant graph and plans
   the region (``perception.rules.plan_region``: the region is the one at the scan's target); when the plan asks
   for a follow-up (``CutPlan.follow_up``: the kept cane's node N + 1 not seen, its seen end close above node N),
   renders the same square scan centred on the cane's seen end, fuses both scans' views and places the cuts again
   on the kept cane extended from that cloud (``perception.follow_up``; the record's ``details.follow_up``), as
   the mission does (``rules.placement.follow_up_within_m: 0`` turns it off). Before that, when the plan asks for
   a second look (``CutPlan.second_look``: a second cut dropped, no point of its span clearing the kept cane),
   renders the square scan of the same target ``rules.placement.second_look_scale`` times wider, fuses both scans'
   views and plans the region again from them (``details.second_look``; a cloud the rules cannot read leaves the
   first plan; a scale of 0 turns it off);
3. scores the plan against the expected cuts (``sim_hw.expected_cuts.score_region``: a cut is placed right on the
   right organ, between the right nodes, within ``tolerance_m`` of the expected point).

The JSON: ``regions``, ``correct_rate`` (correct cuts over regions) and ``correct_rate_ci95`` (its 95 % Wilson
interval: a region is 0.4 % of 244), ``counts`` per category, ``correct_rate_strict`` (the same plans scored without
the expert's tolerance, ``sim.expert``: only the table's own side of every threshold; each record has its
``category_strict``), ``thickness_mae_mm``
(the configured vigour estimator, default the silhouette one) and ``thickness_mae_mm_baseline`` (the thesis' 20
segments), both over the regions whose basal cane was found (the perceived basal cane is one of the expected
basal canes), against the true mean diameter over the vigour window; plus the run's context: the median absolute
thickness errors, how many regions had their thickness measured (``thickness_regions``), the median absolute errors
of eq. 4.2's (lateral, cross) ratios against the expert's (``verticality_median_error``, over the
``verticality_regions`` whose kept cane is not an incorrect cane), the expected decisions,
how many regions could not be planned (``errors``: no cordon, no region at the target), vines, seed, noise, image
size and wall time.

Vines are independent, so they are spread over ``workers`` processes (default: the machine's cores).

``eval_rules_seeds`` runs several seeds side by side: seeds 0 and 1 are the development seeds (every rules change
is judged on them), seeds 2-6 the validation seeds (reported with every rules change, never tuned on); each seed's
summary, and for each set the mean, the worst seed and the pooled rate against ``TARGETS``.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from bench.fusion import pose_perturbation
from bench.parallel import map_jobs
from mission.segmenters import choose_segmenter
from perception import polyline as pl
from perception.config import FusionConfig, SegmenterConfig
from perception.follow_up import replan_with_follow_up
from perception.fusion import fuse_views
from perception.plant_graph import build_plant_graph
from perception.plant_types import CutPlan, PlantGraph, PlantGraphError
from perception.rules import RegionNotFoundError, plan_region
from perception.rules_config import RulesConfig
from perception.segmenter import Segmenter
from perception.types import CameraIntrinsics, Instance, RGBDFrame
from sim_hw.config import SimConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.expected_cuts import (
    CATEGORIES,
    ExpectedRegion,
    expected_regions,
    nearest_organ,
    score_region,
    strict_category,
    true_vigour_mm,
    truth_graph,
)
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.scan_views import SCAN_PITCH_DEG, SCAN_YAW_DEG, square_scan_views
from sim_hw.vine import Vine
from sim_hw.world import base_transform

NOISE_PRESETS = ("perfect", "thesis")


@dataclass
class RegionResult:
    """One scored region (JSON-ready through ``to_json``)."""

    vine: int
    region: int
    expected: str
    decision: str | None
    category: str
    category_strict: str  # without the expert's tolerance (``score_region(strict=True)``)
    vigour_true_mm: float | None
    vigour_mm: float | None
    vigour_baseline_mm: float | None
    error: str | None
    details: dict
    seconds: float

    def to_json(self) -> dict:
        def r(v: float | None) -> float | None:
            return None if v is None else round(float(v), 3)

        return {"vine": self.vine, "region": self.region, "expected": self.expected, "decision": self.decision,
                "category": self.category, "category_strict": self.category_strict,
                "vigour_true_mm": r(self.vigour_true_mm), "vigour_mm": r(self.vigour_mm),
                "vigour_baseline_mm": r(self.vigour_baseline_mm), "error": self.error, "details": self.details,
                "seconds": round(self.seconds, 3)}


def scan(vine: Vine, renderer: VineRenderer, target_world: np.ndarray, T_world_base: np.ndarray, K: CameraIntrinsics,
         sim: SimConfig, segmenter: Segmenter, rng: np.random.Generator, distance_m: float = 0.30,
         n_views: int = 12, pose_error_mm: float = 0.0, pose_error_deg: float = 0.0,
         t0_s: float = 0.0, scale: float = 1.0) -> tuple[list[RGBDFrame], list[list[Instance]]]:
    """The square scan of a target (world): rendered, noisy, segmented frames with poses in base_link (the true
    pose, composed with an injected error when ``pose_error_*`` are set), stamped from ``t0_s``; ``scale``: the
    pattern's yaw and pitch (10 and 5 deg) times this."""
    T_base_world = np.linalg.inv(T_world_base)
    frames, instances = [], []
    views = square_scan_views(target_world, distance_m, n_views, SCAN_YAW_DEG * scale, SCAN_PITCH_DEG * scale)
    for k, T_world_camera in enumerate(views):
        res = renderer.render(T_world_camera, K, rng)
        depth = apply_depth_noise(res.depth_m, res.cos_incidence, res.radius_m, K.fx, sim.depth_noise, rng)
        T = T_base_world @ T_world_camera
        if pose_error_mm or pose_error_deg:
            T = T @ pose_perturbation(rng, pose_error_mm, pose_error_deg)
        frame = RGBDFrame(res.rgb, depth, K, T, t0_s + k * sim.camera.frame_period_s,
                          extras={"class_ids": res.class_ids, "instance_ids": res.instance_ids})
        frames.append(frame)
        instances.append(segmenter.segment(frame))
    return frames, instances


def sim_for(noise: str, sim: SimConfig | None = None) -> SimConfig:
    """The simulator configuration of a noise preset: ``perfect`` turns the depth noise off."""
    if noise not in NOISE_PRESETS:
        raise ValueError(f"noise: expected one of {', '.join(NOISE_PRESETS)}, got {noise!r}")
    s = (sim or SimConfig()).model_copy(deep=True)
    s.depth_noise.enabled = noise != "perfect"
    return s


def true_vigour_of_perceived(plan: CutPlan, expected: ExpectedRegion, vine: Vine, T_world_base: np.ndarray,
                             rules: RulesConfig, graph: PlantGraph | None = None) -> float | None:
    """The true vigour (mm) of the perceived basal cane when it is one of the expected basal canes, else None
    (``graph``: the vine's ``truth_graph``, computed when not given). The perceived cane is the true organ nearest
    to most of its axis points 3 to 15 cm above its base (canes of a spur start side by side: lower down, the
    nearest organ may be the neighbour)."""
    axis = plan.region.basal_axis
    if axis is None or len(axis) < 2:
        return None
    cum = pl.arc_lengths(axis)
    ss = np.linspace(min(0.03, cum[-1]), min(0.15, cum[-1]), 7)
    pts = pl.points_at(axis, ss) @ T_world_base[:3, :3].T + T_world_base[:3, 3]
    near = [nearest_organ(vine, p) for p in pts]
    near = [n for n in near if n[0] is not None and n[2] < 0.01]
    if not near:
        return None
    ids, counts = np.unique([n[0] for n in near], return_counts=True)
    organ = int(ids[np.argmax(counts)])
    if organ in {e.region.basal_cane for e in expected.plans}:
        return true_vigour_mm(vine, graph if graph is not None else truth_graph(vine, T_world_base), organ, rules)
    return None


def evaluate_vine(k: int, seed: int, noise: str, sim: SimConfig | None = None, fusion: FusionConfig | None = None,
                  rules: RulesConfig | None = None, distance_m: float = 0.30, n_views: int = 12,
                  pose_error_mm: float = 0.0, pose_error_deg: float = 0.0, tolerance_m: float = 0.01,
                  basal_tie_m: float = 0.005, target_above_m: float = 0.10, regions: set[int] | None = None,
                  keep: list | None = None, segmenter: SegmenterConfig | None = None) -> list[RegionResult]:
    """Scan, plan and score every region of vine ``k`` (seed ``seed * 1000 + k``); only the region indices in
    ``regions`` when given. ``keep``, when given, receives ``(expected, plan, plant graph)`` per region (for
    diagnosis scripts; ``plan`` and the graph are None where they could not be made). ``segmenter``: the network
    of ``model:FILE`` instead of the oracle at ``noise`` (which then sets the depth noise alone)."""
    s = sim_for(noise, sim)
    fcfg = fusion or FusionConfig()
    rcfg = rules or RulesConfig()
    vine_seed = seed * 1000 + k
    vine = generate_vine(s.procedural, vine_seed)
    T_world_base = base_transform(s.base)
    T_base_world = np.linalg.inv(T_world_base)
    K = intrinsics_from_config(s.camera)
    renderer = VineRenderer(vine, s.camera.min_range_m, s.camera.max_range_m)
    seg = choose_segmenter(segmenter or SegmenterConfig(), lambda: OracleSegmenter(noise, seed=vine_seed))
    rng = np.random.default_rng([seed, k, 0x5C])
    expected = expected_regions(vine, T_world_base, rcfg, plant=k + 1, basal_tie_m=basal_tie_m, expert=s.expert)
    tgraph = truth_graph(vine, T_world_base)

    def rescan(frames: list, instances: list, at_world: np.ndarray, stream: int, index: int, scale: float):
        """A further scan of the region centred on ``at_world`` (its own noise stream), after the views so far: both
        scans' frames and instances, their fusion and its plant graph."""
        f2, i2 = scan(vine, renderer, at_world, T_world_base, K, s, seg,
                      np.random.default_rng([seed, k, stream, index]), distance_m, n_views, pose_error_mm,
                      pose_error_deg, t0_s=len(frames) * s.camera.frame_period_s, scale=scale)
        both = fuse_views(frames + f2, instances + i2, fcfg)
        return frames + f2, instances + i2, both, build_plant_graph(both, rcfg.plant, frames[0].intrinsics, rcfg.vigour)

    out = []
    for exp in expected:
        t0 = time.perf_counter()
        truth = exp.truth
        target_world = truth.origin + np.array([0.0, 0.0, target_above_m])
        frames, instances = scan(vine, renderer, target_world, T_world_base, K, s, seg, rng, distance_m, n_views,
                                 pose_error_mm, pose_error_deg)
        if regions is not None and truth.index not in regions:
            continue  # scanned all the same: the noise's random streams stay those of a whole run
        target = target_world @ T_base_world[:3, :3].T + T_base_world[:3, 3]
        plan: CutPlan | None = None
        graph: PlantGraph | None = None
        error = None
        followed = False
        looked = False
        try:
            result = fuse_views(frames, instances, fcfg)
            graph = build_plant_graph(result, rcfg.plant, frames[0].intrinsics, rcfg.vigour)
            plan = plan_region(result, target, rcfg, plant=k + 1, number=truth.index + 1, frames=frames,
                               instances_per_frame=instances, graph=graph)
            if plan.second_look:
                # Once: the same target scanned with a wider pattern, both scans' views fused, the region planned
                # again from that cloud (decision included), as the mission does. Its depth noise comes from a
                # stream of its own, so that the other regions' stay those of a run without second looks.
                # A cloud the rules cannot read leaves the first plan, as in the mission.
                try:
                    f2, i2, both, g2 = rescan(frames, instances, target_world, 0x5E, truth.index,
                                              rcfg.placement.second_look_scale)
                    plan = plan_region(both, target, rcfg, plant=k + 1, number=truth.index + 1, frames=f2,
                                       instances_per_frame=i2, graph=g2)
                    frames, instances, result, graph, looked = f2, i2, both, g2, True
                except (PlantGraphError, RegionNotFoundError):
                    pass
            if plan.follow_up is not None:
                # Once: scan again centred on the kept cane's seen end, fuse both scans' views, and extend the kept
                # cane from what they show (perception.follow_up): the decision stays the first scan's. The
                # follow-up's pose errors come from a stream of its own, so that the other regions' stay those of a run
                # without follow-ups; the segmenter is the vine's (the same organs missed throughout; its draws are
                # keyed on each view's pose).
                up_world = T_world_base[:3, :3] @ plan.follow_up + T_world_base[:3, 3]
                _, _, _, other = rescan(frames, instances, up_world, 0xF0, truth.index, 1.0)
                plan = replan_with_follow_up(graph, plan, other, rcfg, truth.index + 1)
                followed = True
        except (PlantGraphError, RegionNotFoundError) as e:
            error = f"{type(e).__name__}: {e}"
        if keep is not None:
            keep.append((exp, plan, graph))
        category, details = score_region(exp, plan, vine, T_world_base, tolerance_m)
        category_strict = strict_category(exp, plan, vine, T_world_base, category, tolerance_m)
        details["warnings"] = [] if plan is None else list(plan.warnings)
        details["follow_up"] = followed
        details["second_look"] = looked
        ratios = (None if plan is None else plan.region.verticality, exp.plans[0].region.verticality)
        if all(v is not None for v in ratios):  # eq. 4.2's (lateral, cross) ratios, perceived and the expert's
            details["verticality"] = [[round(float(x), 4) for x in v] for v in ratios]  # type: ignore[union-attr]
        v_true = v_est = v_base = None
        if plan is not None:
            v_true = true_vigour_of_perceived(plan, exp, vine, T_world_base, rcfg, tgraph)
            if v_true is not None:
                v_est, v_base = plan.region.vigour_mm, plan.region.vigour_mm_baseline
        out.append(RegionResult(k, truth.index, exp.decision, None if plan is None else plan.decision, category,
                                category_strict, v_true, v_est, v_base, error, details, time.perf_counter() - t0))
    return out


def _worker(args: tuple) -> list[dict]:
    k, kwargs = args
    return [r.to_json() for r in evaluate_vine(k, **kwargs)]


DEVELOPMENT_SEEDS = (0, 1)  # every rules change is judged on these
VALIDATION_SEEDS = (2, 3, 4, 5, 6)  # reported with every rules change, never tuned on
SEED_SETS = {"development": DEVELOPMENT_SEEDS, "validation": VALIDATION_SEEDS,
             "all": DEVELOPMENT_SEEDS + VALIDATION_SEEDS}
# issue 36's targets for the validation seeds: every seed at least ``worst``, their mean at least ``mean``, and for
# thesis noise the mean thickness error at most ``mae_mm``
TARGETS = {"perfect": {"worst": 0.98, "mean": 0.985}, "thesis": {"worst": 0.85, "mean": 0.90, "mae_mm": 0.5}}


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``2-6``, ``0,1,4``, ``0-1,5`` or a named set (``development`` 0-1, ``validation`` 2-6, ``all``),
    in the order given, each once. ValueError names what is wrong."""
    if text.strip() in SEED_SETS:
        return list(SEED_SETS[text.strip()])
    seeds: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        lo, dash, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi) if dash else int(lo)
        except ValueError:
            raise ValueError(f"seeds: {part!r} is not a seed, a range A-B or one of {', '.join(SEED_SETS)}") from None
        if a < 0 or b < a:
            raise ValueError(f"seeds: {part!r} is not a range of seeds from low to high, at least 0")
        seeds += [x for x in range(a, b + 1) if x not in seeds]
    if not seeds:
        raise ValueError(f"seeds: expected seeds such as 2-6, got {text!r}")
    return seeds


def wilson_ci95(k: int, n: int) -> list[float] | None:
    """The 95 % Wilson score interval of a rate of ``k`` in ``n`` (scipy's ``binomtest``), or None when n is 0."""
    if n == 0:
        return None
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return [round(float(ci.low), 4), round(float(ci.high), 4)]


def seed_set_of(seed: int) -> str:
    return next((name for name in ("development", "validation") if seed in SEED_SETS[name]), "other")


def summarise_set(per_seed: list[dict], noise: str) -> dict:
    """The rates of a set of seeds' summaries: their mean and the worst seed, the regions pooled (with the 95 %
    interval), the mean thickness MAE, and for the validation set whether issue 36's targets are met."""
    rates = [r["correct_rate"] for r in per_seed if r["correct_rate"] is not None]
    strict = [r["correct_rate_strict"] for r in per_seed if r.get("correct_rate_strict") is not None]
    regions = sum(r["regions"] for r in per_seed)
    correct = sum(r["counts"]["correct_cut"] for r in per_seed)
    maes = [r["thickness_mae_mm"] for r in per_seed if r["thickness_mae_mm"] is not None]
    worst = min(per_seed, key=lambda r: (r["correct_rate"] is None, r["correct_rate"] or 0.0))
    out = {"seeds": [r["seed"] for r in per_seed], "regions": regions,
           "mean_correct_rate": round(float(np.mean(rates)), 4) if rates else None,
           "mean_correct_rate_strict": round(float(np.mean(strict)), 4) if strict else None,
           "worst_correct_rate": worst["correct_rate"], "worst_seed": worst["seed"],
           "pooled_correct_rate": round(correct / regions, 4) if regions else None,
           "pooled_correct_rate_ci95": wilson_ci95(correct, regions),
           "mean_thickness_mae_mm": round(float(np.mean(maes)), 3) if maes else None}
    t = TARGETS[noise]
    out["targets"] = t
    out["targets_met"] = bool(rates) and len(rates) == len(per_seed) and min(rates) >= t["worst"] and \
        float(np.mean(rates)) >= t["mean"] and ("mae_mm" not in t or (bool(maes) and float(np.mean(maes)) <= t["mae_mm"]))
    return out


def summarise(records: list[dict], vines: int, seed: int, noise: str, sim: SimConfig, wall_s: float) -> dict:
    """The evaluation's JSON from the per-region records."""
    counts = Counter(r["category"] for r in records)
    strict = sum(1 for r in records if r.get("category_strict", r["category"]) == "correct_cut")
    n = len(records)
    err = [abs(r["vigour_mm"] - r["vigour_true_mm"]) for r in records
           if r["vigour_true_mm"] is not None and r["vigour_mm"] is not None]
    err_b = [abs(r["vigour_baseline_mm"] - r["vigour_true_mm"]) for r in records
             if r["vigour_true_mm"] is not None and r["vigour_baseline_mm"] is not None]
    # eq. 4.2's ratios perceived against the expert's, on the regions whose kept cane is the expert's (not an
    # incorrect cane: a wrong cane's ratios are another cane's)
    vert = np.array([np.abs(np.subtract(*r["details"]["verticality"])) for r in records
                     if r["category"] != "incorrect_cane" and "verticality" in r.get("details", {})]).reshape(-1, 2)
    return {
        "eval": "rules",
        "regions": n,
        "correct_rate": round(counts["correct_cut"] / n, 4) if n else None,
        "correct_rate_ci95": wilson_ci95(counts["correct_cut"], n),
        "counts": {c: counts.get(c, 0) for c in CATEGORIES},
        "correct_rate_strict": round(strict / n, 4) if n else None,
        "thickness_mae_mm": round(float(np.mean(err)), 3) if err else None,
        "thickness_mae_mm_baseline": round(float(np.mean(err_b)), 3) if err_b else None,
        "thickness_median_error_mm": round(float(np.median(err)), 3) if err else None,
        "thickness_median_error_mm_baseline": round(float(np.median(err_b)), 3) if err_b else None,
        "thickness_regions": len(err),
        "verticality_median_error": [round(float(x), 4) for x in np.median(vert, axis=0)] if len(vert) else None,
        "verticality_regions": len(vert),
        "vines": vines,
        "seed": seed,
        "noise": noise,
        "width": sim.camera.width,
        "height": sim.camera.height,
        "expected_decisions": dict(sorted(Counter(r["expected"] for r in records).items())),
        "errors": sum(1 for r in records if r["error"]),
        "wall_s": round(wall_s, 1),
    }


def eval_rules(vines: int = 40, seed: int = 0, noise: str = "thesis", sim: SimConfig | None = None,
               fusion: FusionConfig | None = None, rules: RulesConfig | None = None, workers: int | None = None,
               records: list | None = None, on_done=None, **options) -> dict:
    """Evaluate the rules on ``vines`` procedural vines (module docstring) and return the JSON-ready summary.

    ``records``, when given, receives the per-region records (dicts); ``on_done`` is called after each vine (a
    progress bar); ``options`` go to ``evaluate_vine`` (``distance_m``, ``n_views``, ``pose_error_mm``, ...).
    Deterministic in its arguments except for the timings; ``workers`` > 1 spreads the vines over processes.
    """
    if vines < 1:
        raise ValueError(f"vines: expected at least 1, got {vines}")
    s = sim_for(noise, sim)
    kwargs = {"seed": seed, "noise": noise, "sim": s, "fusion": fusion, "rules": rules, **options}
    workers = min(vines, workers or os.cpu_count() or 1)
    t0 = time.perf_counter()
    per_vine = map_jobs(_worker, [(k, kwargs) for k in range(vines)], workers, on_done=on_done)
    recs = [r for v in per_vine for r in v]
    if records is not None:
        records.extend(recs)
    return {**summarise(recs, vines, seed, noise, s, time.perf_counter() - t0), "segmenter": _source(options)}


def _source(options: dict) -> str:
    """What segmented the views: ``oracle`` or the network's ``model:FILE``."""
    cfg = options.get("segmenter")
    return "oracle" if cfg is None else str(cfg.source)


def eval_rules_seeds(seeds: list[int], vines: int = 40, noise: str = "thesis", sim: SimConfig | None = None,
                     fusion: FusionConfig | None = None, rules: RulesConfig | None = None, workers: int | None = None,
                     records: list | None = None, on_done=None, **options) -> dict:
    """``eval_rules`` on each of ``seeds``, their vines spread over ``workers`` processes together: each seed's
    summary (``per_seed``, with its set: development, validation or other; ``compute_s`` the seconds its regions
    took) and each set's mean, worst and pooled rates (``sets``, ``summarise_set``). ``records`` receives every
    region's record with its ``seed``; ``on_done`` is called after each vine."""
    if vines < 1:
        raise ValueError(f"vines: expected at least 1, got {vines}")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: expected distinct seeds, got {seeds}")
    s = sim_for(noise, sim)
    jobs = [(k, {"seed": seed, "noise": noise, "sim": s, "fusion": fusion, "rules": rules, **options})
            for seed in seeds for k in range(vines)]
    workers = min(len(jobs), workers or os.cpu_count() or 1)
    t0 = time.perf_counter()
    per_vine = map_jobs(_worker, jobs, workers, on_done=on_done)
    wall = time.perf_counter() - t0
    per_seed = []
    for i, seed in enumerate(seeds):
        recs = [dict(r, seed=seed) for v in per_vine[i * vines:(i + 1) * vines] for r in v]
        if records is not None:
            records.extend(recs)
        summary = summarise(recs, vines, seed, noise, s, 0.0)
        del summary["wall_s"]
        per_seed.append({**summary, "set": seed_set_of(seed), "compute_s": round(sum(r["seconds"] for r in recs), 1)})
    sets = {name: summarise_set([r for r in per_seed if r["set"] == name], noise)
            for name in ("development", "validation", "other") if any(r["set"] == name for r in per_seed)}
    return {"eval": "rules", "noise": noise, "vines": vines, "seeds": list(seeds), "per_seed": per_seed, "sets": sets,
            "segmenter": _source(options), "wall_s": round(wall, 1)}
