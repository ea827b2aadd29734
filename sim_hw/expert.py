"""The expert's reading of a true vine: which decision-table row a region meets and where its cuts go, on the
true geometry.

This module is written apart from ``perception.rules`` on purpose, and imports nothing from it (a test checks):
the mission's and ``eval rules``' scores compare what the rules decide on *perceived* geometry with what this
module decides on the *truth*, so a bug in the rules' code cannot grade itself. It reads the same configuration
(the decision table's rows, the placement's parameters: what the agronomist asked for), not the same code.

Everything here works on the true vine as a ``PlantGraph`` in ``base_link`` (``expected_cuts.truth_graph``: true
axes, diameters, parentage and nodes, no cloud points):

- ``row_holds(when, region)``: whether the true assessments meet one row's conditions (a condition left out
  holds; one the region has no value for fails); ``table_decision(region, table)`` is the first row met;
- ``readings_within(region, assessment, tolerance)``: the other ways an expert measuring by hand could read the
  region, where a true measurement lies within ``sim.expert``'s tolerance of its threshold (the vigour band's
  edges, eq. 4.2's alphas, the spacing threshold), each with why; ``table_decision`` on each gives the decisions
  the expert could also take;
- ``neighbour_origins(graph, root)``: the origins of the region roots next to ``root`` on its cordon, one on
  each side at most (eq. 4.4 measures the spacing to them);
- ``chord_verticality(graph, cane, length_m, lateral_deg, cross_deg)``: eq. 4.2 on the chord from where the cane
  emerges from its parent to ``length_m`` along it (its end when shorter; 0: the whole cane);
- ``expert_cuts(graph, region, decision, placement, plant, number)``: the cuts, in order (eq. 4.5, Fig. 5.6),
  each as an arc length on its true organ and the window it may fall in:

  - kept cane (spur and replacement cuts): half way along the cane between node N and node N + 1, window
    between them; without node N + 1, ``cut_above_node_m`` above node N (above the last node, or the cane's base,
    when it has fewer), window from there to the cane's end (anywhere above keeps the same nodes);
  - base bud: half way between where the cane emerges and its first node, window between them; without a node,
    ``cut_above_node_m`` above where it emerges, window to its end;
  - parent (the second cut, not when the parent is the cordon): half way between where the kept cane and the
    next organ up the parent emerge (the parent's end when none), when that span is at least
    ``min_parent_span_m``; where the parent's surface there is nearer than ``kept_clearance_m`` to the kept cane's
    true surface, the first point up the span, in 1 mm steps, that clears it; none: no second cut (the expert
    will not nick the kept cane), and the span's midpoint is an *optional* cut (``optional_parent_cut``), as it
    is when the span is too short;
  - clean: on the region's root, ``clean_cut_offset_m`` outside the cordon's true surface, and never above the
    root's first branch or (for a cane) first node: half way to it when that is nearer; window from where the
    root leaves the cordon to that limit.

The expert sees the true spans and emergences, so the perception-side allowances (``span_uncertainty_m``,
``next_organ_margin_m``) play no part here.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from core.cut import Cut
from perception import polyline as pl
from perception.plant_types import Organ, PlantGraph, PruningRegion
from perception.rules_config import AssessmentConfig, Conditions, DecisionRow, PlacementConfig
from sim_hw.config import ExpertConfig

STEP_M = 0.001  # the resolution of the searches along an organ (m)


# ---------------------------------------------------------------------------------------------- decision
def row_holds(when: Conditions, region: PruningRegion) -> bool:
    """Whether ``region``'s true assessments meet every condition ``when`` gives."""
    has_cane = region.basal_cane is not None
    checks = [
        (when.location, lambda v: region.location in v),
        (when.has_cane, lambda v: has_cane == v),
        (when.new_region, lambda v: has_cane and region.new == v),
        (when.too_close, lambda v: region.too_close == v),
        (when.vertical, lambda v: region.vertical is not None and region.vertical == v),
        (when.vigour_in_band, lambda v: region.vigour_in_band is not None and region.vigour_in_band == v),
        (when.growth, lambda v: region.growth in v),
        (when.basal_parent, lambda v: region.basal_parent in v),
    ]
    return all(value is None or test(value) for value, test in checks)


def table_decision(region: PruningRegion, table: Sequence[DecisionRow]) -> tuple[str, int, str]:
    """(decision, row index, reason) of the first row of ``table`` that ``region`` meets."""
    for k, row in enumerate(table):
        if row_holds(row.when, region):
            return row.cut, k, row.reason or row.cut
    raise ValueError("decision_table: no row holds (its last row must have no conditions)")


def readings_within(region: PruningRegion, a: AssessmentConfig,
                    tol: ExpertConfig) -> list[tuple[PruningRegion, list[str]]]:
    """The region as the expert could also read it (module docstring): for every combination of the assessments
    whose true value lies within ``tol`` of its threshold (vigour in the band, vertical, too close), the region
    with those assessments read the other way, and why each could be. Empty when no value is that close."""
    flips: list[tuple[str, bool, str]] = []
    if region.vigour_mm is not None and region.vigour_in_band is not None:
        v = region.vigour_mm
        edge = min(a.vigour_band_mm, key=lambda e: abs(v - e))
        if abs(v - edge) < tol.vigour_tolerance_mm:
            flips.append(("vigour_in_band", not region.vigour_in_band,
                          f"vigour {v:.2f} mm within {tol.vigour_tolerance_mm} mm of the band's edge {edge}"))
    if region.verticality is not None and region.vertical is not None:
        t = tol.angle_tolerance_deg
        angles = [float(np.degrees(np.arctan(r))) for r in region.verticality]
        alphas = (a.alpha_lateral_deg, a.alpha_cross_deg)
        can_be = (all(x - t < al for x, al in zip(angles, alphas, strict=True)) if not region.vertical
                  else any(x + t > al for x, al in zip(angles, alphas, strict=True)))
        if can_be:
            near = [f"{name} {x:.2f} deg" for name, x, al in zip(("lateral", "cross"), angles, alphas, strict=True)
                    if abs(x - al) < t]
            flips.append(("vertical", not region.vertical,
                          f"{' and '.join(near)} within {t} deg of alpha"))
    if region.spacing_m is not None and abs(region.spacing_m - a.spacing_threshold_m) < tol.spacing_tolerance_m:
        flips.append(("too_close", not region.too_close,
                      f"spacing {1000 * region.spacing_m:.1f} mm within {1000 * tol.spacing_tolerance_m:.1f} mm of "
                      f"the threshold {1000 * a.spacing_threshold_m:.1f} mm"))
    out = []
    for k in range(1, len(flips) + 1):
        for combo in itertools.combinations(flips, k):
            changes: dict[str, Any] = {name: value for name, value, _ in combo}
            out.append((dataclasses.replace(region, **changes),
                        [why for _, _, why in combo]))
    return out


# ---------------------------------------------------------------------------------------------- assessments
def neighbour_origins(graph: PlantGraph, root: Organ) -> list[np.ndarray]:
    """Origins of the nearest region root on each side of ``root`` along its cordon (at most two)."""
    others = [o for o in graph.region_roots() if o.parent == root.parent and o.id != root.id]
    before = [o for o in others if o.parent_s < root.parent_s]
    after = [o for o in others if o.parent_s >= root.parent_s]
    out = []
    if before:
        out.append(max(before, key=lambda o: o.parent_s).origin)
    if after:
        out.append(min(after, key=lambda o: o.parent_s).origin)
    return out


def chord_verticality(graph: PlantGraph, cane: Organ, length_m: float, lateral_deg: float,
                      cross_deg: float) -> tuple[bool, tuple[float, float]]:
    """Eq. 4.2 on the true cane: (vertical, (lean along the row, lean across it) as ratios to the rise)."""
    if length_m > 0.0:
        a, b = cane.point_at(cane.base_s), cane.point_at(min(cane.length, cane.base_s + length_m))
    else:
        a, b = cane.origin, cane.end
    up = pl.unit(graph.up)
    row = pl.unit(graph.row - up * float(graph.row @ up))
    d = b - a
    rise = max(abs(float(d @ up)), 1e-9)
    ratios = (abs(float(d @ row)) / rise, abs(float(d @ np.cross(up, row))) / rise)
    return bool(ratios[0] <= np.tan(np.radians(lateral_deg)) and ratios[1] <= np.tan(np.radians(cross_deg))), ratios


# ---------------------------------------------------------------------------------------------- placement
def _node_s(graph: PlantGraph, cane: Organ) -> list[float]:
    return sorted(n.parent_s for n in graph.nodes_of(cane.id))


def kept_cane_cut_s(graph: PlantGraph, cane: Organ, p: PlacementConfig) -> tuple[float, tuple[float, float]]:
    """(arc length, window) of the kept-cane cut on the true cane."""
    nodes, n = _node_s(graph, cane), p.count_nodes
    if len(nodes) >= n + 1:
        return (nodes[n - 1] + nodes[n]) / 2.0, (nodes[n - 1], nodes[n])
    below = nodes[min(n, len(nodes)) - 1] if nodes else cane.base_s
    s = min(below + p.cut_above_node_m, cane.length)
    return s, (below, max(cane.length, s))


def base_bud_cut_s(graph: PlantGraph, cane: Organ, p: PlacementConfig) -> tuple[float, tuple[float, float]]:
    """(arc length, window) of the base-bud cut on the true cane."""
    above = [s for s in _node_s(graph, cane) if s > cane.base_s]
    if above:
        return (cane.base_s + above[0]) / 2.0, (cane.base_s, above[0])
    s = min(cane.base_s + p.cut_above_node_m, cane.length)
    return s, (cane.base_s, max(cane.length, s))


def parent_span_s(graph: PlantGraph, cane: Organ) -> tuple[float, float]:
    """Along the kept cane's parent: (where the kept cane emerges, where the next organ up emerges or the end)."""
    parent = graph.organs[cane.parent]  # type: ignore[index]
    ups = [o.along for o in graph.children(parent.id) if o.class_name != "node" and o.id != cane.id
           and o.along > cane.along]
    return cane.along, min(ups, default=parent.length)


def surface_gap(cane: Organ, parent: Organ, s: float) -> float:
    """Distance (m) between the parent's surface at arc length ``s`` and the kept cane's true surface, over the
    part of the cane outside its parent."""
    p = parent.point_at(s)
    outside = pl.after(cane.axis, cane.base_s)
    start = cane.base_s if len(outside) >= 2 else 0.0
    s_c, d, _ = pl.closest_one(outside if len(outside) >= 2 else cane.axis, p)
    return float(d - cane.diameter_at(start + s_c) / 2.0 - parent.diameter_at(s) / 2.0)


def parent_cut_s(graph: PlantGraph, cane: Organ, p: PlacementConfig) -> tuple[float | None, tuple[float, float]]:
    """(arc length or None, span) of the second cut on the kept cane's parent: None when the span is shorter than
    ``min_parent_span_m`` or no point of its upper half clears the kept cane by ``kept_clearance_m``."""
    parent = graph.organs[cane.parent]  # type: ignore[index]
    a, b = parent_span_s(graph, cane)
    if b - a < p.min_parent_span_m:
        return None, (a, b)
    mid = (a + b) / 2.0
    for s in [mid, *np.arange(mid + STEP_M, b, STEP_M), b - STEP_M / 2.0]:
        if s < b and surface_gap(cane, parent, float(s)) >= p.kept_clearance_m:
            return float(s), (a, b)
    return None, (a, b)


def clean_cut_s(graph: PlantGraph, root: Organ, p: PlacementConfig) -> tuple[float, tuple[float, float]]:
    """(arc length, window) of the clean cut on the region's root."""
    cordon = graph.organs[root.parent]  # type: ignore[index]
    leave = root.length
    for s in np.arange(0.0, root.length, STEP_M):
        s_c, d, _ = cordon.closest(root.point_at(float(s)))
        if d >= cordon.diameter_at(s_c) / 2.0 + p.clean_cut_offset_m:
            leave = float(s)
            break
    limit = min([root.length, *(o.along for o in graph.children(root.id) if o.class_name != "node")])
    first_node = next((s for s in _node_s(graph, root) if s >= root.base_s), None)
    if root.class_name == "cane" and first_node is not None:
        limit = min(limit, first_node)
    s = min(leave, (root.base_s + limit) / 2.0) if limit > root.base_s else leave
    return s, (min(root.base_s, s), max(limit, s))


def _cut(graph: PlantGraph, organ: Organ, s: float, window: tuple[float, float], decision: str, role: str,
         designation: str, order: int) -> Cut:
    t = organ.tangent_at(s)
    return Cut(organ.point_at(s), t, designation=designation, kind=decision, role=role, organ=organ.id,
               organ_class=organ.class_name, direction=pl.across(t, graph.view), s=float(s),
               between=(float(window[0]), float(window[1])), order=order)


def expert_cuts(graph: PlantGraph, region: PruningRegion, decision: str, p: PlacementConfig, plant: int,
                number: int) -> list[Cut]:
    """The expert's cuts of a decision on the true region, in cut order (module docstring)."""
    specs: list[tuple[Organ, float, tuple[float, float], str]] = []
    if decision == "clean_cut":
        root = graph.organs[region.root]
        specs.append((root, *clean_cut_s(graph, root, p), "clean"))
    elif decision in ("spur_cut", "replacement_cut", "base_bud_cut") and region.basal_cane is not None:
        cane = graph.organs[region.basal_cane]
        if decision == "base_bud_cut":
            specs.append((cane, *base_bud_cut_s(graph, cane, p), "base_bud"))
        else:
            specs.append((cane, *kept_cane_cut_s(graph, cane, p), "kept_cane"))
        parent = graph.organs[cane.parent]  # type: ignore[index]
        if parent.class_name != "cordon":
            s, span = parent_cut_s(graph, cane, p)
            if s is not None:
                specs.append((parent, s, span, "parent"))
    return [_cut(graph, o, s, w, decision, role, f"{plant}.{number}.{k + 1}", k + 1)
            for k, (o, s, w, role) in enumerate(specs)]


def optional_parent_cut(graph: PlantGraph, region: PruningRegion, decision: str, cuts: list[Cut], plant: int,
                        number: int) -> list[Cut]:
    """The second cut an expert may make or not: the span's midpoint on a parent (not the cordon) where the
    expert's own cuts have none (the span is short, or the kept cane hugs the parent)."""
    if decision not in ("spur_cut", "replacement_cut", "base_bud_cut") or region.basal_cane is None:
        return []
    cane = graph.organs[region.basal_cane]
    parent = graph.organs[cane.parent]  # type: ignore[index]
    if parent.class_name == "cordon" or any(c.role == "parent" for c in cuts):
        return []
    a, b = parent_span_s(graph, cane)
    if b - a <= 1e-4:
        return []
    return [_cut(graph, parent, (a + b) / 2.0, (a, b), decision, "parent", f"{plant}.{number}.opt", len(cuts) + 1)]
