"""How the mask-width vigour's parameters trade off: its error against the true vigour, per setting, on the same scans.

Re-runs ``vineprune eval rules`` on the vines (the same scans, noise and random streams), keeps, for every region's
perceived basal cane, the width samples the mask-width vigour reads (``measurements.vigour_samples``: per view, the
arc length and width of every sample over the vigour window and the stretch above it, at each read
``perception.rules.add_vigour_observer`` shows), and recomputes the vigour
from them for each ``--percentiles`` value, with the taper fitted (``--taper-min-span-mm``) and without it. It
prints the fitted tapers' spread (per metre of the cane's width, before ``taper_max_per_m`` rejects any); per
setting it prints the error against the expert's vigour (the true mean diameter over the true window) over the
regions whose perceived basal cane lies on the expected one (median distance of its window's axis from the true
axis under ``--on-cane-mm``): mean and median absolute error, 90th percentile, signed bias, and the regions whose
side of the vigour band differs from the defaults' (``fix`` where the setting's side is the true one).

    .venv/bin/python -m bench.diagnostics.vigour --vines 40 --seed 0 --noise perfect --workers 2

``--config FILE`` (as ``vineprune eval rules --config`` takes) sets the simulator and the rules; default: the
defaults. The decision itself is not re-run: a region whose side changes may still fail for another reason (its cuts).
About 8 minutes for 40 vines on 2 workers at perfect noise.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bench.eval_rules import evaluate_vine, sim_for
from mission.config import load_config
from perception import polyline as pl
from perception.measurements import MaskViews, taper_slope, vigour_samples, width_of_samples
from perception.plant_types import Organ
from perception.rules import observing_vigour
from perception.rules_config import VigourConfig
from sim_hw.expected_cuts import truth_graph
from sim_hw.procedural import generate_vine
from sim_hw.world import base_transform


def _vine(args: tuple[int, int, str, str | None]) -> list[dict]:
    k, seed, noise, config = args
    cfg = load_config(config)
    sim = sim_for(noise, cfg.sim)
    # Keyed by the organ object (kept alive here, so its id() is not reused): organ ids are per region's graph.
    seen: dict[int, tuple] = {}

    def recording(cane: Organ, views: MaskViews, vcfg: VigourConfig, read: tuple) -> None:
        samples, a, b, _ = vigour_samples(cane, views, vcfg)
        seen[id(cane)] = (cane, samples, a, b, pl.points_at(cane.axis, np.linspace(a, min(b, cane.length), 11)))

    keep: list = []
    with observing_vigour(recording):
        results = evaluate_vine(k, seed, noise, sim, cfg.perception.fusion, cfg.rules, keep=keep)
    tg = truth_graph(generate_vine(sim.procedural, seed * 1000 + k), base_transform(sim.base))
    rows = []
    for res, (exp, plan, graph) in zip(results, keep, strict=True):
        if plan is None or graph is None or plan.region.basal_cane is None or res.vigour_true_mm is None:
            continue
        cane = graph.organs[plan.region.basal_cane]
        true_cane = exp.plans[0].region.basal_cane
        if id(cane) not in seen or seen[id(cane)][0] is not cane or true_cane is None:
            continue
        _, samples, a, b, window_pts = seen[id(cane)]
        off = float(np.median(pl.closest(tg.organs[true_cane].axis, window_pts)[1]))
        rows.append({"region": f"{k}:{res.region}", "category": res.category, "true": res.vigour_true_mm,
                     "samples": list(samples.values()), "mid": 0.5 * (a + b), "off_m": off})
    return rows


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vines", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", default="perfect", choices=["perfect", "thesis"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--percentiles", default="50,55,60,65,70,75")
    ap.add_argument("--taper-min-span-mm", type=float, default=None, help="default: the configuration's")
    ap.add_argument("--on-cane-mm", type=float, default=4.0)
    ap.add_argument("--config", default=None, help="a config file, as `vineprune eval rules --config` takes")
    return ap.parse_args(argv)


def _tapers(rows: list[dict], vc: VigourConfig) -> None:
    """The fitted tapers' spread, per metre of the cane's median width."""
    rel = []
    for r in rows:
        w = float(np.median(np.concatenate([b for _, b in r["samples"]])))
        slope = taper_slope(r["samples"], vc.taper_min_span_m)  # unbounded: what the bound cuts
        if slope != 0.0:
            rel.append(slope / w)
    if rel:
        q = np.percentile(rel, [0, 1, 50, 99, 100])
        print(f"  fitted taper over {len(rel)} regions, per metre of the median width: min {q[0]:.2f}, 1st pct "
              f"{q[1]:.2f}, median {q[2]:.2f}, 99th pct {q[3]:.2f}, max {q[4]:.2f} (taper_max_per_m "
              f"{vc.taper_max_per_m}: {sum(abs(x) > vc.taper_max_per_m for x in rel)} beyond it)")


def _settings(rows: list[dict], vc: VigourConfig, band: tuple[float, float], span: float, percentiles: str) -> None:
    """Per setting (percentile, with the taper and without): the error against the expert's vigour and the regions
    whose side of the band differs from the defaults'."""
    lo, hi = band

    def inside(v: float) -> bool:
        return lo <= v <= hi

    default = {r["region"]: 1000 * width_of_samples(r["samples"], r["mid"], vc.width_percentile, vc.taper_min_span_m,
                                                    vc.taper_max_per_m) for r in rows}
    for taper in (span, np.inf):
        for q in (float(x) for x in percentiles.split(",")):
            err, flips = [], []
            for r in rows:
                v = 1000 * width_of_samples(r["samples"], r["mid"], q, taper, vc.taper_max_per_m)
                err.append(v - r["true"])
                if inside(v) != inside(default[r["region"]]):
                    tag = "fix" if inside(v) == inside(r["true"]) else "BREAK"
                    flips.append(f"{r['region']} ({r['category']}) {r['true']:.2f}: {default[r['region']]:.2f} -> "
                                 f"{v:.2f} {tag}")
            a = np.abs(err)
            name = "no taper" if not np.isfinite(taper) else f"taper over {1000 * taper:.0f} mm"
            print(f"  percentile {q:4.1f}, {name:18s}: MAE {a.mean():.3f} mm, median {np.median(a):.3f}, p90 "
                  f"{np.percentile(a, 90):.3f}, bias {np.mean(err):+.3f}; band side changed: {flips or 'none'}")


def main(argv: list[str] | None = None) -> None:
    args = _parse(argv)
    vc = load_config(args.config).rules.vigour
    lo, hi = load_config(args.config).rules.assessment.vigour_band_mm
    span = vc.taper_min_span_m if args.taper_min_span_mm is None else args.taper_min_span_mm / 1000.0
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:
        jobs = [(k, args.seed, args.noise, args.config) for k in range(args.vines)]
        rows = [r for part in ex.map(_vine, jobs) for r in part]
    rows = [r for r in rows if r["off_m"] < args.on_cane_mm / 1000.0 and len(r["samples"]) >= vc.min_mask_views]
    print(f"seed {args.seed}, {args.noise}, {args.vines} vines: {len(rows)} regions whose basal cane was measured "
          f"on the expected one")
    _tapers(rows, vc)
    _settings(rows, vc, (lo, hi), span, args.percentiles)


if __name__ == "__main__":
    main()
