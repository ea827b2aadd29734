"""Why regions of the rules evaluation are not correct: the expert's and the perceived view of each, side by side.

Re-runs ``vineprune eval rules`` on the vines and regions named (the same scans, noise and random streams as the
whole evaluation: the other regions of a vine are scanned too, not planned) and prints, per region, the category,
both decisions with the assessments behind them (location, basal cane and its parent, verticality ratios, vigour,
spacing), both plans' cuts (organ, role, arc length, bounds) and warnings, and, where the kept cane grows on a
spur or an arm, the span of the parent above it (where the kept cane and the next organ up emerge) as the expert
and the perceived graph measure it: the second cut is made when the span reaches ``min_parent_span_m``.

    .venv/bin/python -m bench.diagnostics.rules_regions --noise perfect 0:0 1:1 10:3
    .venv/bin/python -m bench.diagnostics.rules_regions --noise perfect --records /tmp/perfect.jsonl   # every failure

``--records`` reads the per-region file ``vineprune eval rules --records FILE`` writes and takes its regions that
are not correct.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from typing import cast

import numpy as np

from bench.eval_rules import evaluate_vine, sim_for
from mission.config import load_config
from perception import polyline as pl
from perception.plant_graph import set_base
from perception.plant_types import CutPlan, Organ, PlantGraph, PruningRegion
from perception.rules import parent_span
from perception.rules_config import PlantGraphConfig, RulesConfig
from sim_hw.expected_cuts import ExpectedRegion, score_region, truth_graph
from sim_hw.geometry import closest_on_polyline
from sim_hw.procedural import generate_vine
from sim_hw.world import base_transform


def _region(r: PruningRegion) -> str:
    vert = "-" if r.verticality is None else f"{r.verticality[0]:.3f}/{r.verticality[1]:.3f}"
    vig = "-" if r.vigour_mm is None else f"{r.vigour_mm:.2f}"
    sp = "-" if r.spacing_m is None else f"{r.spacing_m:.3f}"
    return (f"{r.location} root {r.root_class} {r.root}, canes {r.canes}, basal {r.basal_cane} on {r.basal_parent} "
            f"(new {r.new}, repl {r.replacement}), vertical {r.vertical} ({vert}), vigour {vig} mm (in band "
            f"{r.vigour_in_band}), spacing {sp} m (too close {r.too_close})")


def _cuts(plan: CutPlan) -> list[str]:
    return [f"{c.designation} {c.role} on {c.organ_class} {c.organ} at s {c.s:.4f} in [{c.between[0]:.4f}, "
            f"{c.between[1]:.4f}] (moved {1000 * c.moved_m:.1f} mm)" for c in plan.cuts]


def _span(graph: PlantGraph, cane: int | None) -> str:
    if cane is None or graph.organs[cane].parent is None:
        return "-"
    parent = graph.organs[graph.organs[cane].parent]  # type: ignore[index]
    if parent.class_name == "cordon":
        return "on the cordon"
    a, b = parent_span(graph, graph.organs[cane])
    nxt = [c.id for c in graph.children(parent.id) if c.class_name != "node" and c.id != cane
           and abs(c.along - b) < 1e-9]
    return (f"{parent.class_name} {parent.id} (length {parent.length:.4f}): kept cane at {a:.4f}, "
            f"{'next organ ' + str(nxt[0]) if nxt else 'the end'} at {b:.4f}: span {1000 * (b - a):.1f} mm; "
            f"the kept cane leaves it at {_lead_angle(graph.organs[cane], parent):.0f} deg")


def _lead_angle(cane: Organ, parent: Organ) -> float:
    """Angle (deg) between the kept cane's first 15 mm outside its parent and the parent's axis where it emerges
    (small: the cane grows nearly in line with its parent, where its emergence is ill-defined)."""
    t_cane = pl.unit(cane.point_at(min(cane.base_s + 0.015, cane.length)) - cane.point_at(cane.base_s))
    t_par = parent.tangent_at(min(cane.along, parent.length), span=0.01)
    return float(np.degrees(np.arccos(np.clip(t_cane @ t_par, -1.0, 1.0))))


def _basal_seen(tgraph: PlantGraph, graph: PlantGraph, cane: int | None, plan: CutPlan, pc: PlantGraphConfig) -> str:
    """Whether the perceived graph has the expert's basal cane: the perceived cane whose axis runs nearest the true
    cane's first 5 cm from where it emerges (median distance), how far the point where its axis leaves its parent
    is from the true one, where along the parent it emerges against the true emergence (by the junction model or the
    cues' mean, ``plant_graph.set_base``), and whether it is in the perceived region."""
    if cane is None:
        return "-"
    true = tgraph.organs[cane]
    p = true.point_at(true.base_s)
    probe = [true.point_at(min(true.base_s + d, true.length)) for d in np.arange(0.0, 0.0501, 0.005)]
    best = None
    for o in graph.organs.values():
        if o.class_name != "cane" or len(o.axis) < 2:
            continue
        d = float(np.median([closest_on_polyline(o.axis, q)[1] for q in probe]))
        if best is None or d < best[0]:
            best = (d, o)
    if best is None:
        return f"true cane {cane}: no perceived cane at all"
    d, o = best
    base = 1000 * float(np.linalg.norm(o.point_at(o.base_s) - p))
    where = "in the region" if o.id in plan.region.canes else "not in the region"
    par = graph.organs[o.parent] if o.parent is not None else None
    s_true = closest_on_polyline(o.axis, p)[0]
    emerges = ""
    if par is not None and true.parent is not None and par.class_name in ("spur", "arm"):
        true_par = tgraph.organs[true.parent]
        kept = (o.base_s, o.emerge_s)
        set_base(o, par, pc.model_copy(update={"junction_window_m": 0.0}))
        mean = cast(float, o.emerge_s)  # set_base sets it
        o.base_s, o.emerge_s = kept
        by = "the cues' mean" if abs(o.along - mean) < 1e-9 else f"the junction model (the cues' mean: {mean:.4f})"
        err = 1000 * (true_par.closest(par.point_at(o.along))[0] - true.along)
        emerges = f"; it emerges at s {o.along:.4f} on its parent by {by}, {err:+.1f} mm along the true parent"
    return (f"true cane {cane}: nearest perceived cane {o.id} ({where}, on {par.class_name if par else None} {o.parent}, "
            f"instances {list(o.instances)}, length {o.length:.3f} m, base_s {o.base_s:.3f}), axis {1000 * d:.1f} mm "
            f"(median) from the true cane's first 5 cm, passing the true emergence at s {s_true:.3f}; the point where "
            f"its axis leaves its parent {base:.1f} mm from the true one{emerges}")


def _wanted(ap: argparse.ArgumentParser, args: argparse.Namespace) -> dict[int, set[int]]:
    """The regions to look at per vine: those named, and the records' that are not correct."""
    wanted: dict[int, set[int]] = defaultdict(set)
    for pair in args.regions:
        v, r = pair.split(":")
        wanted[int(v)].add(int(r))
    if args.records:
        with open(args.records) as f:
            for rec in map(json.loads, f):
                if rec["category"] != "correct_cut":
                    wanted[rec["vine"]].add(rec["region"])
    if not wanted:
        ap.error("name regions (VINE:REGION) or --records")
    return wanted


def _expert(exp: ExpectedRegion, tgraph: PlantGraph) -> None:
    """The expert's plans of a region (and its alternatives) and its optional cuts."""
    for j, e in enumerate(exp.plans):
        print(f"  expert{'' if j == 0 else f' alt {j}'}: {e.decision} — {_region(e.region)}")
        for c in _cuts(e):
            print(f"      {c}")
        for w in e.warnings:
            print(f"      ! {w}")
        print(f"      span: {_span(tgraph, e.region.basal_cane)}")
    for oc in exp.optional:
        print(f"      optional {oc.role} on {oc.organ} at s {oc.s:.4f} in [{oc.between[0]:.4f}, {oc.between[1]:.4f}]")


def _perceived(exp: ExpectedRegion, plan: CutPlan, graph: PlantGraph | None, tgraph: PlantGraph, details: dict,
               rules: RulesConfig) -> None:
    """The perceived plan of a region beside the expert's: its cuts, warnings, span, basal cane and the score's checks."""
    print(f"  perceived: {plan.decision} (row {plan.rule}) — {_region(plan.region)}")
    for c in _cuts(plan):
        print(f"      {c}")
    for w in plan.warnings:
        print(f"      ! {w}")
    if graph is not None:
        print(f"      span: {_span(graph, plan.region.basal_cane)}")
        print(f"      expert's basal cane: {_basal_seen(tgraph, graph, exp.plans[0].region.basal_cane, plan, rules.plant)}")
    for c in details["checks"]:
        print(f"      check: {json.dumps(c)}")
    if plan.region.vigour_point is not None and exp.plans[0].region.vigour_point is not None:
        d = 1000 * float(np.linalg.norm(plan.region.vigour_point - exp.plans[0].region.vigour_point))
        print(f"      vigour windows' centres {d:.1f} mm apart")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("regions", nargs="*", help="VINE:REGION pairs (the records' vine and region fields)")
    ap.add_argument("--records", help="a file written by eval rules --records: its regions that are not correct")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", default="thesis", choices=("perfect", "thesis"))
    ap.add_argument("--config", default=None)
    args = ap.parse_args(argv)
    wanted = _wanted(ap, args)
    cfg = load_config(args.config)
    rules: RulesConfig = cfg.rules
    sim = sim_for(args.noise, cfg.sim)
    T = base_transform(sim.base)
    for k in sorted(wanted):
        keep: list = []
        results = evaluate_vine(k, args.seed, args.noise, sim, cfg.perception.fusion, rules, regions=wanted[k], keep=keep)
        vine = generate_vine(sim.procedural, args.seed * 1000 + k)
        tgraph = truth_graph(vine, T)
        for res, (exp, plan, graph) in zip(results, keep, strict=True):
            category, details = score_region(exp, plan, vine, T)
            print(f"=== vine {k} region {res.region}: {category} (expected {res.expected}, planned {res.decision})")
            _expert(exp, tgraph)
            if plan is None:
                print(f"  perceived: no plan ({res.error})")
                continue
            _perceived(exp, plan, graph, tgraph, details, rules)


if __name__ == "__main__":
    main()
