"""How well the plant graph measures where each cane emerges from its spur or arm, against the true vine.

Scans vines as ``vineprune eval rules`` does (same scans, noise and random streams), matches every perceived cane
that grows on a spur or an arm to the true cane most of its points lie on (and its parent to the true parent), and
measures, in the true parent's arc length, where the cane emerges by each cue of ``plant_graph.set_base``: the axis
extrapolated back to the parent's surface (``axis``), their weighted means with the seen base
(``visible_emergence``) over several windows (``wW winNmm``; ``w1.00``: the seen base alone), the configured mean
(``mean``), the junction model (``junction``: the two fitted cylinders, where both fit their points within
``junction_max_misfit_m`` and their axes cross at ``junction_min_angle_deg`` or more; ``junction ungated``:
wherever the fit runs; ``junction, parent r ...``: with the
other choice of ``junction_fit_parent_radius``; ``junction, cane r ...``: of ``junction_fit_child_radius``;
``junction|mean ...``: the model where it passes, else the mean)
and what the graph uses (``used``). Each region's scan has its own graph: a true cane seen in several
counts once per scan, and spans are between neighbours in one scan's graph. It prints the mean absolute error of
each against the true emergence (where the true axis leaves the true parent's surface) and of the span between a
cane and the next cane up the same parent (the span the second cut is placed in), the 90th percentile of the
absolute emergence error and how many are over 9 mm, and, with ``--worst N``, the largest errors.

    .venv/bin/python -m bench.diagnostics.emergence --vines 20 --noise perfect --workers 2
"""

from __future__ import annotations

import argparse
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from typing import cast

import numpy as np

from bench.eval_rules import evaluate_vine, sim_for
from mission.config import load_config
from perception import polyline as pl
from perception.junction import junction_emergence
from perception.measurements import leave_s
from perception.plant_graph import extended, set_base, visible_emergence
from perception.plant_types import Organ
from perception.rules_config import PlantGraphConfig
from sim_hw.expected_cuts import nearest_organ, truth_graph
from sim_hw.procedural import generate_vine
from sim_hw.world import base_transform

WEIGHTS = (0.25, 0.5, 0.75, 1.0)
WINDOWS = (0.005, 0.01, 0.02, 0.03)
LINE_WINDOWS = (0.01, 0.02, 0.03)


def line_emergence(child, parent, window_m: float, back_m: float = 0.06) -> float | None:
    """Where along ``parent`` the straight line fitted to the child's points within ``window_m`` (along its axis) of its
    lowest seen point, extended back by up to ``back_m``, leaves the parent's surface (m); None without enough points
    or when the line passes farther than the parent's radius from its axis."""
    if len(child.points) < 8 or len(child.axis) < 2 or len(parent.axis) < 2:
        return None
    s_child, _, _ = pl.closest(child.axis, child.points)
    low = child.points[s_child <= float(np.min(s_child)) + window_m]
    if len(low) < 8:
        return None
    c0 = low.mean(axis=0)
    t = np.linalg.svd(low - c0, full_matrices=False)[2][0]
    if t @ (child.end - child.origin) < 0:
        t = -t
    lam = np.linspace(-back_m, 0.0, 121)
    line = c0[None, :] + lam[:, None] * t[None, :]
    known = np.isfinite(parent.diameters)
    r = np.where(known, parent.diameters / 2.0, np.nanmedian(parent.diameters[known]) / 2.0 if known.any() else 0.0)
    _, d, _ = pl.closest(parent.axis, line)
    k = int(np.argmin(d))
    if d[k] > float(np.max(r)):
        return None
    seg = line[k:]
    b = leave_s(seg, parent.axis, r)
    return float(parent.closest(pl.point_at(seg, b))[0])


def _match(organ, vine, T: np.ndarray) -> int | None:
    """The true organ most of a perceived organ's points lie nearest to."""
    pts = organ.points[:: max(1, len(organ.points) // 40)]
    ids = [nearest_organ(vine, T[:3, :3] @ p + T[:3, 3])[0] for p in pts]
    ids = [i for i in ids if i is not None]
    return Counter(ids).most_common(1)[0][0] if ids else None


def _in_truth(true_parent, parent, s: float) -> float:
    """Arc length along the true parent of the point ``s`` along the perceived parent."""
    return float(true_parent.closest(parent.point_at(float(s)))[0])


def _cues(o: Organ, parent: Organ, tp: Organ, pc: PlantGraphConfig) -> dict[str, float]:
    """Where the perceived cane ``o`` emerges from its perceived ``parent`` by each cue (module docstring), in the arc
    length of the true parent ``tp``; ``pc``: the plant graph's config. The cane's base is as it was afterwards."""
    kept = (o.base_s, o.emerge_s)
    set_base(o, parent, None)
    axis = cast(float, o.emerge_s)  # set_base sets it
    set_base(o, parent, pc.model_copy(update={"junction_window_m": 0.0}))
    mean = cast(float, o.emerge_s)
    o.base_s, o.emerge_s = kept
    reach = extended(parent, pc.tip_extension_m)

    cues = {"axis": _in_truth(tp, parent, axis), "mean": _in_truth(tp, parent, mean),
            "used": _in_truth(tp, parent, cast(float, o.emerge_s))}
    if pc.junction_window_m > 0.0:
        fit_r, fit_c, gated = pc.junction_fit_parent_radius, pc.junction_fit_child_radius, pc.junction_max_misfit_m
        other = "junction, parent r " + ("median" if fit_r else "fitted")
        other_c = "junction, cane r " + ("median" if fit_c else "fitted")
        angle = pc.junction_min_angle_deg
        for gate, fr, fc, name in ((gated, fit_r, fit_c, "junction"), (np.inf, fit_r, fit_c, "junction ungated"),
                                   (gated, not fit_r, fit_c, other), (gated, fit_r, not fit_c, other_c)):
            j = junction_emergence(o, reach, parent.points, mean, pc.junction_window_m,
                                   pc.junction_parent_window_m, pc.junction_min_points, gate, fr, fc,
                                   angle if gate == gated else 0.0)
            if j is not None:
                cues[name] = _in_truth(tp, parent, float(np.clip(j.emerge_s, 0.0, reach.length)))
            if gate == gated:
                cues[name.replace("junction", "junction|mean")] = cues.get(name, cues["mean"])
    for win in LINE_WINDOWS:
        ln = line_emergence(o, reach, win)
        if ln is not None:
            cues[f"line win{1000 * win:.0f}mm"] = _in_truth(tp, parent, float(np.clip(ln, o.parent_s, reach.length)))
    for win in WINDOWS:
        seen = visible_emergence(o, reach, win, pc.emerge_gap_m)
        if seen is None:
            continue
        seen = float(np.clip(seen, o.parent_s, reach.length))
        for w in WEIGHTS:
            cues[f"w{w:.2f} win{1000 * win:.0f}mm"] = _in_truth(tp, parent, (1.0 - w) * axis + w * seen)
    return cues


def measure_vine(args: tuple[int, int, str, str | None]) -> list[dict]:
    """Per matched cane of vine ``k``: its cues and the truth, in the true parent's arc length."""
    k, seed, noise, config = args
    cfg = load_config(config)
    sim = sim_for(noise, cfg.sim)
    keep: list = []
    evaluate_vine(k, seed, noise, sim, cfg.perception.fusion, cfg.rules, keep=keep)
    vine = generate_vine(sim.procedural, seed * 1000 + k)
    T = base_transform(sim.base)
    tg = truth_graph(vine, T)
    pc = cfg.rules.plant
    rows: list[dict] = []
    for exp, _, graph in keep:
        if graph is None:
            continue
        for o in graph.organs.values():
            if o.class_name != "cane" or o.parent is None:
                continue
            parent = graph.organs[o.parent]
            if parent.class_name not in ("spur", "arm"):
                continue
            t_id, tp_id = _match(o, vine, T), _match(parent, vine, T)
            if t_id not in tg.organs or tg.organs[t_id].parent != tp_id or tp_id not in tg.organs:
                continue
            tc, tp = tg.organs[t_id], tg.organs[tp_id]
            cues = _cues(o, parent, tp, pc)
            rows.append({"vine": k, "scan": exp.index, "cane": o.id, "true_cane": t_id, "parent": tp_id, "truth": tc.along, **cues})
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vines", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", default="perfect", choices=("perfect", "thesis"))
    ap.add_argument("--config", default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--worst", type=int, default=0)
    args = ap.parse_args(argv)
    jobs = [(k, args.seed, args.noise, args.config) for k in range(args.vines)]
    with ProcessPoolExecutor(args.workers) as ex:
        rows = [r for rs in ex.map(measure_vine, jobs) for r in rs]
    report(rows, args.worst)


def report(rows: list[dict], worst: int) -> None:
    """Mean absolute errors per cue (mm): of the emergence and of the span to the next cane up the same parent."""
    cues = sorted({c for r in rows for c in r if c in ("axis", "mean", "used") or c.startswith(("w", "line", "junction"))})
    by_parent: dict[tuple[int, int, int], list[dict]] = {}  # neighbours within one scan's graph
    for r in rows:
        by_parent.setdefault((r["vine"], r["scan"], r["parent"]), []).append(r)
    pairs = []
    for group in by_parent.values():
        group.sort(key=lambda r: r["truth"])
        pairs += [(a, b) for a, b in zip(group, group[1:], strict=False) if a["true_cane"] != b["true_cane"]]
    print(f"{len(rows)} canes on spurs or arms matched to true canes, {len(pairs)} spans between neighbours")
    print(f"{'cue':24s} {'canes':>6s} {'emerge MAE':>11s} {'bias':>7s} {'spans':>6s} {'span MAE':>9s} {'order ok':>9s} "
          f"{'p90':>6s} {'> 9 mm':>6s}")
    for c in cues:
        e = np.array([r[c] - r["truth"] for r in rows if c in r])
        sp = [(b[c] - a[c]) - (b["truth"] - a["truth"]) for a, b in pairs if c in a and c in b]
        order = [(b[c] > a[c]) for a, b in pairs if c in a and c in b and b["truth"] - a["truth"] > 0.005]
        print(f"{c:24s} {len(e):6d} {1000 * np.mean(np.abs(e)):11.2f} {1000 * np.mean(e):7.2f} {len(sp):6d} "
              f"{1000 * np.mean(np.abs(sp)) if sp else float('nan'):9.2f} {sum(order):4d}/{len(order):<4d} "
              f"{1000 * np.percentile(np.abs(e), 90):6.2f} {int(np.sum(np.abs(e) > 0.009)):6d}")
    if worst:
        print("worst emergences by the cue in use:")
        for r in sorted(rows, key=lambda r: -abs(r["used"] - r["truth"]))[:worst]:
            print(f"  vine {r['vine']} region {r['scan']} cane {r['cane']} (true {r['true_cane']} on {r['parent']}): "
                  f"truth {r['truth']:.4f}, used {r['used']:.4f}, mean {r['mean']:.4f}, axis {r['axis']:.4f}")


if __name__ == "__main__":
    main()
