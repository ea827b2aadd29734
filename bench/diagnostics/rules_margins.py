"""How close the expert's decisions of the rules evaluation lie to the thresholds they depend on.

The expert's table is sharp: a basal cane 6.9 mm thick gets a base-bud cut, one 7.0 mm thick a spur cut. A
region whose true measurements lie within perception's precision of such an edge is a coin flip for any
estimator with that precision, however unbiased. For every region of the procedural vines of ``vineprune eval
rules`` (the same vines: seed ``seed * 1000 + k``; no rendering), this prints the thresholds within reach:

- ``vigour``: the basal cane's true vigour within ``--vigour-mm`` of an edge of ``assessment.vigour_band_mm``
  (where the decision depends on it: a region neither ventral nor without a cane nor a new one too close);
- ``vertical``: a verticality angle (eq. 4.2, lateral or cross) within ``--angle-deg`` of its alpha (likewise);
- ``spacing``: a new region's spacing within ``--spacing-mm`` of ``spacing_threshold_m``;
- ``span``: a second cut the expert makes on a span within ``--span-mm`` above ``min_parent_span_m`` (perception
  counts a measured span 5 mm short, ``span_uncertainty_m``, as reaching it; a larger error skips the cut);
- ``window``: a second cut the expert moves up to clear the kept cane with less than ``--window-mm`` of its span
  left above it (perception stays ``next_organ_margin_m`` below a next organ it measures a few mm off).

It also counts the regions with an expected plan the expert's tolerance allows (``sim.expert``, the figures'
``correct_rate`` against ``correct_rate_strict``).

With ``--records FILE`` (``vineprune eval rules --records``, the same seed and vines) it also says which regions
perception got wrong and how many of those, and of the correct ones, had a threshold within reach.

    .venv/bin/python -m bench.diagnostics.rules_margins --vines 40 --seed 0 --records /tmp/rec_s0.jsonl
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from bench.eval_rules import sim_for
from mission.config import load_config
from perception.rules import parent_span
from sim_hw.expected_cuts import ExpectedRegion, expected_regions, truth_graph
from sim_hw.procedural import generate_vine
from sim_hw.world import base_transform


def margins(exp: ExpectedRegion, graph, cfg, prec: dict[str, float]) -> list[str]:
    """The thresholds within ``prec`` of the primary plan's true measurements (module docstring)."""
    plan = exp.plans[0]
    r = plan.region
    a, p = cfg.assessment, cfg.placement
    out = []
    decided_by_cane = r.location != "ventral" and r.basal_cane is not None and not (r.new and r.too_close)
    if decided_by_cane and r.vigour_mm is not None:
        edge = min(abs(r.vigour_mm - e) for e in a.vigour_band_mm)
        if edge < prec["vigour"]:
            out.append(f"vigour {r.vigour_mm:.2f} mm ({edge:.2f} from the band's edge)")
    if decided_by_cane and r.verticality is not None:
        for name, ratio, alpha in (("lateral", r.verticality[0], a.alpha_lateral_deg),
                                   ("cross", r.verticality[1], a.alpha_cross_deg)):
            d = abs(float(np.degrees(np.arctan(ratio))) - alpha)
            if d < prec["angle"]:
                out.append(f"vertical: {name} {np.degrees(np.arctan(ratio)):.2f} deg ({d:.2f} from {alpha})")
    if r.new and r.spacing_m is not None and r.location != "ventral":
        d = 1000.0 * abs(r.spacing_m - a.spacing_threshold_m)
        if d < prec["spacing"]:
            out.append(f"spacing {1000 * r.spacing_m:.1f} mm ({d:.1f} from the threshold)")
    parent_cut = next((c for c in plan.cuts if c.role == "parent"), None)
    if parent_cut is not None and r.basal_cane is not None:
        lo, hi = parent_span(graph, graph.organs[r.basal_cane])
        d = 1000.0 * (hi - lo - p.min_parent_span_m)
        if 0.0 <= d < prec["span"]:
            out.append(f"span {1000 * (hi - lo):.1f} mm ({d:.1f} above min_parent_span_m)")
        left = 1000.0 * (hi - parent_cut.s)
        if parent_cut.s > (lo + hi) / 2.0 + 1e-4 and left < prec["window"]:
            out.append(f"window: the second cut {left:.1f} mm below the top of its span")
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vines", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default=None)
    ap.add_argument("--records", help="the per-region file of vineprune eval rules --records (same seed, vines)")
    ap.add_argument("--vigour-mm", type=float, default=0.25, help="vigour precision (mm)")
    ap.add_argument("--angle-deg", type=float, default=1.0, help="verticality angle precision (deg)")
    ap.add_argument("--spacing-mm", type=float, default=3.0, help="spacing precision (mm)")
    ap.add_argument("--span-mm", type=float, default=5.0, help="span precision beyond span_uncertainty_m (mm)")
    ap.add_argument("--window-mm", type=float, default=2.0, help="second-cut clearance window precision (mm)")
    args = ap.parse_args(argv)
    cfg = load_config(args.config)
    sim = sim_for("perfect", cfg.sim)
    prec = {"vigour": args.vigour_mm, "angle": args.angle_deg, "spacing": args.spacing_mm, "span": args.span_mm,
            "window": args.window_mm}
    records = {}
    if args.records:
        with open(args.records) as f:
            records = {(r["vine"], r["region"]): r for r in map(json.loads, f)}
    near: dict[tuple[int, int], list[str]] = {}
    total = tolerant = 0
    for k in range(args.vines):
        vine = generate_vine(sim.procedural, args.seed * 1000 + k)
        T = base_transform(sim.base)
        graph = truth_graph(vine, T)
        for exp in expected_regions(vine, T, cfg.rules, plant=k + 1, expert=cfg.sim.expert):
            total += 1
            tolerant += any(exp.within)
            m = margins(exp, graph, cfg.rules, prec)
            if m:
                near[(k, exp.index)] = m
    print(f"seed {args.seed}, {args.vines} vines, {total} regions; within reach of a threshold (vigour "
          f"{args.vigour_mm} mm, angle {args.angle_deg} deg, spacing {args.spacing_mm} mm, span {args.span_mm} mm, "
          f"window {args.window_mm} mm): {len(near)}; with a plan the expert's tolerance (sim.expert) allows: "
          f"{tolerant}")
    for key in sorted(near):
        cat = records.get(key, {}).get("category", "")
        print(f"  {key[0]}:{key[1]} {cat:18s} " + "; ".join(near[key]))
    if records:
        wrong = {k for k, r in records.items() if r["category"] != "correct_cut"}
        print(f"records: {len(records)} regions, {len(wrong)} not correct, of which {len(wrong & set(near))} near a "
              f"threshold: {sorted(f'{v}:{r}' for v, r in wrong & set(near))}; not near one: "
              f"{sorted(f'{v}:{r}' for v, r in wrong - set(near))}; correct and near one: "
              f"{len(set(near) - wrong)}")


if __name__ == "__main__":
    main()
