"""Agronomic pruning rules (thesis 1.2, 4.2.2, 5.1.6): assessments per region, the decision table, cut placement.

``assess_regions(graph, config) -> list[PruningRegion]`` measures every region of a plant graph: location (eq.
4.1), canes (depth-first), basal cane (closest to the cordon *along the plant*), its parent (new region /
replacement), growth direction, verticality (eq. 4.2), vigour (both estimators) and the spacing to the adjacent
regions (eq. 4.4).

``decide(region, config) -> (decision, row index, reason)`` walks the decision table (``RulesConfig.decision_table``,
first matching row wins). The default table:

| # | when | decision |
|---|---|---|
| 0 | the region is ventral | clean cut |
| 1 | the region has no cane | no cut (left for a person) |
| 2 | new region (basal cane on the cordon) and closer than the spacing threshold to a neighbour | clean cut |
| 3 | basal cane vertical, vigour in the band, parent a spur or the cordon | spur cut |
| 4 | basal cane vertical, vigour in the band, parent an arm | replacement cut |
| 5 | otherwise | base-bud cut |

``place_cuts(graph, region, decision, config, plant, number) -> (cuts, warnings)`` puts the cuts (eq. 4.5, Fig. 5.6):

- **kept cane** (spur and replacement cuts): the first ``count_nodes`` (N) nodes of the basal cane are kept: the
  cut is at the midpoint between node N and node N + 1, or ``cut_above_node_m`` (d) above node N when node N + 1
  is missing (fewer than N nodes: d above the last one, with a warning). A cane whose first node seen lies more
  than ``first_node_within_m`` above its base, across a stretch of over ``hidden_stretch_m`` no view saw, has a
  first node presumed hidden there and counted (``hidden_first_node``, with a warning);
- **base bud** (base-bud cut): the basal cane is cut at the midpoint between where it emerges from its parent and
  its first node above that, or d above where it emerges without a node;
- **parent** (the second cut of spur, replacement and base-bud cuts, not when the parent is the cordon): on the
  parent, at the midpoint between where the kept cane and the next organ up the parent emerge (the parent's end
  when there is none), when that span is at least ``min_parent_span_m`` (less ``span_uncertainty_m`` for a
  measured span: a second cut on a short parent is optional, a missing one leaves old wood; measured no further
  than the parent's seen end, past which a next organ emerges from a tip no view saw) and the parent's
  surface there stays ``kept_clearance_m`` clear of the kept cane; where it does not, the cut moves up to the
  first point in the upper half of the span that clears it, at least ``next_organ_margin_m`` below where the next
  organ emerges when there is one (a measured emergence is a few mm off: above that the cut may pass over the
  next organ's true emergence and leave it on the plant); where none clears, the blades would cut into the kept
  cane: no second cut, a warning, and the plan asks for a second look (``CutPlan.second_look``, below);
- **clean** (clean cut): on the region's root, ``clean_cut_offset_m`` outside the cordon's surface, and below the
  root's first branch or node.

Each eq. 4.5 point is computed on the straight line between its two points and then moved onto the organ's
axis (``Cut.moved_m`` says how far); the cut direction is across the organ's axis, facing the cameras (eq. 4.6
in 3D). Cuts are ordered with the cut on the kept cane first, so a failed second cut leaves a plant a person can
finish, and designated ``Plant.Region.Order``.

``plan_region(fusion, target, config, ...) -> CutPlan`` is the whole stage for one scanned region. When the node a
kept-cane or base-bud cut is placed above was not seen and the cane's seen end lies close above the last node seen
(``placement.follow_up_within_m``), the plan's ``follow_up`` names that end: the caller scans again centred there,
fuses both scans' views together and places the cuts again on the kept cane extended from that cloud (once;
``perception.follow_up``, called by ``bench.eval_rules`` and the mission's region subtree). When a second cut was
dropped because no point of its span clears the kept cane (``kept_clearance_m``), or because the span reaches
``min_parent_span_m`` (less ``span_uncertainty_m``) counted to a next organ past the parent's seen end but not
counted to that end (the parent's top unresolved), the plan's ``second_look`` is
set (``placement.second_look_scale`` > 0): the caller scans the region again, centred on the same target, with the
square pattern ``second_look_scale`` times wider, fuses both scans' views and plans the region again from that
cloud, decision included (once; before a follow-up, which the new plan may then ask for). A kept cane that seems
to hug its parent is most often one whose gap to it, or a touching neighbour's points, the first views did not
resolve; the wider pattern sees round them (figures in docs/rules.md).

Vigour observers (for diagnosis: ``bench.diagnostics.vigour``): ``add_vigour_observer(observer)`` registers a
callable that ``measure_vigour`` calls after every mask-width read of a cane's vigour, as ``observer(cane, views,
vigour_config, read)``: the cane, the segmented views, the ``VigourConfig`` and what
``measurements.vigour_mask_width_read`` returned (the width in m or None, and the stretch read above the window or
None). ``remove_vigour_observer`` takes it out; ``observing_vigour`` does both round a ``with`` block. Observers
run in registration order, in the calling thread, and must not change what they are shown; with none registered a
measurement costs one check of an empty list more.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from core.cut import Cut
from core.observers import Observers
from perception import polyline as pl
from perception.fusion import FusionResult
from perception.measurements import (
    MaskViews,
    leave_s,
    location,
    spacing,
    verticality,
    verticality_chord,
    vigour_baseline,
    vigour_mask_width_read,
    vigour_profile,
    vigour_silhouette,
    vigour_window,
)
from perception.plant_graph import build_plant_graph
from perception.plant_types import CutPlan, Organ, PlantGraph, PlantGraphError, PruningRegion
from perception.rules_config import Conditions, PlacementConfig, RulesConfig, VigourConfig
from perception.types import CameraIntrinsics, Instance, RGBDFrame


class RegionNotFoundError(LookupError):
    """No pruning region of the plant graph grows near the scanned target."""


# observer(cane, views, vigour config, (width m or None, stretch read above the window or None)); module docstring
VigourObserver = Callable[[Organ, MaskViews, VigourConfig, tuple[float | None, tuple[float, float] | None]], None]
# ``observer(cane, views, vigour_config, read)`` after every mask-width vigour read of ``measure_vigour``
_vigour_observers: Observers[VigourObserver] = Observers()
add_vigour_observer = _vigour_observers.add
remove_vigour_observer = _vigour_observers.remove
observing_vigour = _vigour_observers.observing


# ---------------------------------------------------------------------------------------------- assessments
def _basal(graph: PlantGraph, canes: list[int]) -> int | None:
    if not canes:
        return None
    order = {c: k for k, c in enumerate(canes)}
    return min(canes, key=lambda c: (graph.plant_distance(c), order[c]))


def measure_vigour(cane: Organ, graph: PlantGraph, config: RulesConfig | None = None,
                   views: MaskViews | None = None
                   ) -> tuple[float | None, float | None, str | None, tuple[float, float] | None]:
    """(vigour by the configured estimator, vigour by the thesis' baseline, the estimator used), in mm, and the
    stretch (m above where the cane emerges) the mask-width estimator read above its window and ``hidden_step_m``
    when those were hidden in every view (``measurements.vigour_samples``; else None).

    ``mask_width`` needs ``views`` and falls back to ``silhouette``; a cane without points (a graph built from
    known geometry) is measured on its diameter profile (``profile``). Each mask-width read is shown to the vigour
    observers (``add_vigour_observer``)."""
    cfg = config or RulesConfig()
    est = cfg.vigour.estimator
    if len(cane.points) == 0:
        v = vigour_profile(cane, cfg.vigour)
        return (None, None, None, None) if v is None else (1000.0 * v, 1000.0 * v, "profile", None)
    base = vigour_baseline(cane, graph, cfg.vigour)
    base_mm = None if base is None else 1000.0 * base
    if est == "baseline":
        return base_mm, base_mm, "baseline", None
    if est == "mask_width" and views is not None:
        m, above = vigour_mask_width_read(cane, views, cfg.vigour)
        if _vigour_observers:
            _vigour_observers.notify(cane, views, cfg.vigour, (m, above))
        if m is not None:
            read = None if above is None else (above[0] - cane.base_s, above[1] - cane.base_s)
            return 1000.0 * m, base_mm, "mask_width", read
    sil = vigour_silhouette(cane, graph, cfg.vigour)
    return (None if sil is None else 1000.0 * sil), base_mm, "silhouette", None


def assess_region(graph: PlantGraph, root: Organ, index: int, neighbours: Sequence[np.ndarray],
                  config: RulesConfig | None = None, views: MaskViews | None = None) -> PruningRegion:
    """The assessments of the region of ``root`` (module docstring); ``neighbours``: the origins of the adjacent
    regions (at most one on each side along the cordon); ``views``: the segmented views, for the mask-width
    vigour."""
    cfg = config or RulesConfig()
    a = cfg.assessment
    if root.parent is None or graph.organs[root.parent].class_name != "cordon":
        raise PlantGraphError(f"organ {root.id} ({root.class_name}): a region root must grow from the cordon")
    cordon = graph.organs[root.parent]
    sub = [root.id, *graph.descendants(root.id)]
    canes = [i for i in sub if graph.organs[i].class_name == "cane"]
    basal = _basal(graph, canes)
    basal_parent = growth = vertical = ratios = vig = vig_b = vpoint = estimator = basal_axis = read = None
    new = replacement = False
    if basal is not None:
        c = graph.organs[basal]
        basal_parent = graph.organs[c.parent].class_name if c.parent is not None else None
        new = basal_parent == "cordon"
        replacement = basal_parent == "arm"
        d = c.end - c.origin
        growth = "up" if float(d @ graph.up) >= 0.0 else "down"
        chord = verticality_chord(c, a.verticality_length_m, a.verticality_base_skip_m,
                                  a.verticality_start == "junction")
        vertical, ratios = verticality(*chord, graph.up, graph.row, a.alpha_lateral_deg, a.alpha_cross_deg)
        vig, vig_b, estimator, read = measure_vigour(c, graph, cfg, views)
        vpoint = c.point_at(float(np.mean(vigour_window(c, cfg.vigour))))
        basal_axis = pl.after(c.axis, c.base_s)
    sp = spacing(root.origin, neighbours, a.spacing_aggregate)
    in_band = None if vig is None else bool(a.vigour_band_mm[0] <= vig <= a.vigour_band_mm[1])
    return PruningRegion(
        index=index, root=root.id, root_class=root.class_name, cordon=cordon.id, origin=root.origin.copy(),
        cordon_s=root.parent_s, location=location(root, cordon, graph.up, a), canes=canes, basal_cane=basal,
        basal_parent=basal_parent, new=new, replacement=replacement, growth=growth, vertical=vertical,
        verticality=ratios, vigour_mm=vig, vigour_mm_baseline=vig_b, spacing_m=sp, vigour_in_band=in_band,
        too_close=bool(sp is not None and sp < a.spacing_threshold_m), vigour_point=vpoint, vigour_estimator=estimator,
        basal_axis=basal_axis, vigour_read_m=read,
    )


def adjacent_origins(graph: PlantGraph, root: Organ, extra: Sequence[np.ndarray] = ()) -> list[np.ndarray]:
    """Origins of the previous and the next region along ``root``'s cordon, among the graph's region roots and
    the ``extra`` origins (projected on the cordon); at most one on each side."""
    cordon = graph.organs[root.parent]  # type: ignore[index]
    here = root.parent_s
    cands: list[tuple[float, np.ndarray]] = [(o.parent_s, o.origin) for o in graph.region_roots()
                                             if o.parent == cordon.id and o.id != root.id]
    for p in extra:
        s, _, _ = cordon.closest(np.asarray(p, float))
        cands.append((s, np.asarray(p, float)))
    before = [c for c in cands if c[0] < here]
    after = [c for c in cands if c[0] >= here]
    out = []
    if before:
        out.append(max(before, key=lambda c: c[0])[1])
    if after:
        out.append(min(after, key=lambda c: c[0])[1])
    return out


def assess_regions(graph: PlantGraph, config: RulesConfig | None = None, extra_neighbours: Sequence[np.ndarray] = (),
                   views: MaskViews | None = None) -> list[PruningRegion]:
    """Every region of the graph, indexed along the cordon(s)."""
    roots = graph.region_roots()
    return [assess_region(graph, r, k, adjacent_origins(graph, r, extra_neighbours), config, views)
            for k, r in enumerate(roots)]


# ---------------------------------------------------------------------------------------------- decision
def conditions_hold(when: Conditions, region: PruningRegion) -> bool:
    """All the given conditions of a decision-table row hold for ``region`` (an unknown assessment fails)."""
    if when.location is not None and region.location not in when.location:
        return False
    if when.has_cane is not None and (region.basal_cane is not None) != when.has_cane:
        return False
    if when.new_region is not None and (region.basal_cane is None or region.new != when.new_region):
        return False
    if when.too_close is not None and region.too_close != when.too_close:
        return False
    if when.vertical is not None and (region.vertical is None or region.vertical != when.vertical):
        return False
    if when.vigour_in_band is not None and (region.vigour_in_band is None or region.vigour_in_band != when.vigour_in_band):
        return False
    if when.growth is not None and region.growth not in when.growth:
        return False
    return not (when.basal_parent is not None and region.basal_parent not in when.basal_parent)


def decide(region: PruningRegion, config: RulesConfig | None = None) -> tuple[str, int, str]:
    """(decision, row index, reason) of the first decision-table row whose conditions hold."""
    cfg = config or RulesConfig()
    for k, row in enumerate(cfg.decision_table):
        if conditions_hold(row.when, region):
            return row.cut, k, row.reason or row.cut
    raise AssertionError("the decision table ends with an unconditional row")  # pragma: no cover


# ---------------------------------------------------------------------------------------------- placement
def eq45_point(p1: np.ndarray, p2: np.ndarray, d: float) -> np.ndarray:
    """Eq. 4.5: the point at distance ``d`` from ``p1`` towards ``p2`` (``d = D / 2``: the midpoint)."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    D = float(np.linalg.norm(p2 - p1))
    if D < 1e-12:
        return p1.copy()
    w1 = abs(D - d) / D if d <= D else 0.0
    return w1 * p1 + (1.0 - w1) * p2


def _cut_on(organ: Organ, straight: np.ndarray, s_range: tuple[float, float], view: np.ndarray) -> tuple[float, np.ndarray,
                                                                                                         np.ndarray, float]:
    """Move a straight-line point onto the organ's axis, within ``s_range``: (s, point, axis, moved)."""
    s, _, _ = organ.closest(straight)
    s = float(np.clip(s, min(s_range), max(s_range)))
    s = float(np.clip(s, 0.0, organ.length))
    q = organ.point_at(s)
    return s, q, organ.tangent_at(s), float(np.linalg.norm(q - straight))


def hidden_first_node(graph: PlantGraph, cane: Organ, placement: PlacementConfig) -> float | None:
    """Arc length where a count node hidden in every view is presumed, below the cane's first node seen; None when
    none is.

    A cane's first count node lies within ``first_node_within_m`` of where it leaves its parent (its base buds
    below it). When the first node seen lies further up and the stretch between the cane's base and that node
    holds a gap longer than ``hidden_stretch_m`` with no cloud point of the cane (the parent's wood or another cane
    in front in every view; from the base itself when the cane's lowest points are above it), the first node was
    hidden there: it is presumed in the middle of that gap's part within ``first_node_within_m`` of the base (of
    the whole gap when it lies above). A cane without cloud points (a graph built from known geometry) has every
    node in the graph."""
    if placement.first_node_within_m <= 0.0 or len(cane.points) == 0:
        return None
    base = cane.base_s
    first = next((n.parent_s for n in graph.nodes_of(cane.id) if n.parent_s > base), None)
    if first is None or first - base <= placement.first_node_within_m:
        return None
    s_pts = pl.closest(cane.axis, cane.points)[0]
    seen = np.sort(np.concatenate([[base], s_pts[(s_pts > base) & (s_pts < first)], [first]]))
    i = int(np.argmax(np.diff(seen)))
    lo, hi = float(seen[i]), float(seen[i + 1])
    if hi - lo <= placement.hidden_stretch_m:
        return None
    top = min(hi, base + placement.first_node_within_m)
    return (lo + top) / 2.0 if top > lo else (lo + hi) / 2.0


def count_nodes_of(graph: PlantGraph, cane: Organ, placement: PlacementConfig | None = None) -> list[float]:
    """Arc lengths of the cane's count nodes: its nodes in the graph, in order from its origin, with a first node
    presumed hidden (``hidden_first_node``) when ``placement`` is given and one is. (A perceived graph only holds
    the nodes the cameras saw; a true one has its nodes buried in the parent's wood taken out.)"""
    nodes = [n.parent_s for n in graph.nodes_of(cane.id)]
    hidden = None if placement is None else hidden_first_node(graph, cane, placement)
    return nodes if hidden is None else sorted([*nodes, hidden])


def kept_cane_s(graph: PlantGraph, cane: Organ, placement: PlacementConfig) -> tuple[float, float, list[str]]:
    """Arc lengths (p1, p2) along the cane of the two points eq. 4.5 places the kept-cane cut between; p2 is
    ``p1 + d`` when node N + 1 is missing. The cut itself is the midpoint, or ``p2`` when it is the d-point."""
    warnings: list[str] = []
    s_nodes = count_nodes_of(graph, cane, placement)
    n, d = placement.count_nodes, placement.cut_above_node_m
    if len(s_nodes) >= n + 1:
        return s_nodes[n - 1], s_nodes[n], warnings
    if len(s_nodes) == n:
        warnings.append(f"cane {cane.id}: node {n + 1} not seen; cut {d:.3f} m above node {n}")
        return s_nodes[n - 1], s_nodes[n - 1] + d, warnings
    base = s_nodes[-1] if s_nodes else cane.base_s
    warnings.append(f"cane {cane.id}: only {len(s_nodes)} of {n} count nodes seen; cut {d:.3f} m above "
                    + ("the last one" if s_nodes else "its base"))
    return base, base + d, warnings


def base_bud_s(graph: PlantGraph, cane: Organ, placement: PlacementConfig) -> tuple[float, float, bool]:
    """(p1, p2, midpoint?) of the base-bud cut: where the cane emerges and its first node above that (or the base
    + d): the base buds stay, everything above them goes."""
    s_nodes = [s for s in count_nodes_of(graph, cane, placement) if s > cane.base_s]
    if s_nodes:
        return cane.base_s, s_nodes[0], True
    return cane.base_s, cane.base_s + placement.cut_above_node_m, False


def parent_span(graph: PlantGraph, cane: Organ) -> tuple[float, float]:
    """(where the kept cane emerges, where the next organ up the parent emerges or the parent's end), along the
    parent (Fig. 5.6's lower extremities of the two canes)."""
    parent = graph.organs[cane.parent]  # type: ignore[index]
    above = [c.along for c in graph.children(parent.id) if c.class_name != "node" and c.id != cane.id
             and c.along > cane.along]
    return cane.along, (min(above) if above else parent.length)


def clean_cut_limit(graph: PlantGraph, root: Organ) -> float:
    """How far up the root a clean cut may go and still remove the whole region: below its first branch and,
    for a cane, below its first node."""
    ups = [c.along for c in graph.children(root.id) if c.class_name != "node"]
    if root.class_name == "cane":
        ups += [s for s in count_nodes_of(graph, root) if s >= root.base_s][:1]
    return min([root.length, *ups])


def clean_cut_s(graph: PlantGraph, root: Organ, offset: float) -> float:
    """Arc length along the root ``offset`` outside the cordon's surface, and below the root's first branch or
    node (half way to it when that is closer)."""
    cordon = graph.organs[root.parent]  # type: ignore[index]
    r = np.where(np.isfinite(cordon.diameters), cordon.diameters / 2.0, cordon.radius) + offset
    s = min(leave_s(root.axis, cordon.axis, r), root.length)
    limit = clean_cut_limit(graph, root)
    return min(s, (root.base_s + limit) / 2.0) if limit > root.base_s else s


def place_cuts(graph: PlantGraph, region: PruningRegion, decision: str, config: RulesConfig | None = None,
               plant: int = 1, number: int | None = None) -> tuple[list[Cut], list[str]]:
    """The ordered cuts of a decision (module docstring) and the placement warnings."""
    cuts, warnings, _ = place_cuts_blocked(graph, region, decision, config, plant, number)
    return cuts, warnings


def place_cuts_blocked(graph: PlantGraph, region: PruningRegion, decision: str, config: RulesConfig | None = None,
                       plant: int = 1, number: int | None = None) -> tuple[list[Cut], list[str], bool]:
    """``place_cuts`` and whether a second cut was dropped because no point of its span clears the kept cane
    (``kept_clearance_m``): what asks for a second look (``CutPlan.second_look``)."""
    cfg = config or RulesConfig()
    p = cfg.placement
    number = region.index + 1 if number is None else number
    specs: list[tuple[Organ, np.ndarray, tuple[float, float], str]] = []  # organ, straight point, range, role
    warnings: list[str] = []
    blocked = False
    root = graph.organs[region.root]
    if decision == "clean_cut":
        s = clean_cut_s(graph, root, p.clean_cut_offset_m)
        specs.append((root, root.point_at(s), (min(root.base_s, s), max(clean_cut_limit(graph, root), s)),
                      "clean"))
    elif decision in ("spur_cut", "replacement_cut", "base_bud_cut"):
        if region.basal_cane is None:
            warnings.append(f"region {number}: {decision} needs a basal cane and none was seen; no cut placed")
        else:
            cane = graph.organs[region.basal_cane]
            hidden = hidden_first_node(graph, cane, p)
            if hidden is not None:
                warnings.append(f"cane {cane.id}: its first node seen is more than {p.first_node_within_m:.3f} m above its "
                                f"base across a stretch no view saw; a first node presumed hidden at s = {hidden:.3f} m")
            if decision == "base_bud_cut":
                s1, s2, mid = base_bud_s(graph, cane, p)
                if not mid:
                    warnings.append(f"cane {cane.id}: no node seen; base-bud cut {p.cut_above_node_m:.3f} m above its base")
                straight = eq45_point(cane.point_at(s1), cane.point_at(s2), (s2 - s1) / 2.0 if mid else p.cut_above_node_m)
                specs.append((cane, straight, (s1, s2), "base_bud"))
            else:
                s1, s2, w = kept_cane_s(graph, cane, p)
                warnings.extend(w)
                d = (s2 - s1) / 2.0 if not w else p.cut_above_node_m
                straight = eq45_point(cane.point_at(s1), cane.point_at(s2), d)
                if s2 > cane.length:
                    warnings.append(f"cane {cane.id}: the cut falls beyond the seen end of the cane; placed at its end")
                specs.append((cane, straight, (s1, s2), "kept_cane"))
            parent = graph.organs[cane.parent]  # type: ignore[index]
            if parent.class_name != "cordon":
                a, b = parent_span(graph, cane)
                # A next organ measured to emerge past the parent's seen end grows from its hidden tip, which lies
                # somewhere between the two: the span is measured only as far as the parent is seen.
                seen = min(b, parent.length)
                if seen - a < p.min_parent_span_m - p.span_uncertainty_m:
                    past = "" if b <= parent.length else f" as far as it is seen (the next organ {b - a:.3f} m above)"
                    warnings.append(f"{parent.class_name} {parent.id}: extends {seen - a:.3f} m above the kept cane{past}, "
                                    f"less than min_parent_span_m ({p.min_parent_span_m} m) less span_uncertainty_m "
                                    f"({p.span_uncertainty_m} m); no second cut")
                    # Counted to the next organ it would be made: the views did not resolve the parent's top.
                    blocked |= b - a >= p.min_parent_span_m - p.span_uncertainty_m
                else:
                    # The kept cane's radius there: its vigour (the diameter measured 1-6 cm above its base).
                    radius = None if region.vigour_mm is None else region.vigour_mm / 2000.0
                    nxt = p.next_organ_margin_m if b < parent.length - 1e-9 else 0.0  # b: a next organ, not the end
                    mid_pt, clear, fell_back = parent_cut_point(parent, cane, a, b, p.kept_clearance_m, radius, below_next=nxt,
                                                                fallback_below_next=p.next_organ_margin_fallback_m)
                    if fell_back:
                        warnings.append(f"{parent.class_name} {parent.id}: no point next_organ_margin_m "
                                        f"({p.next_organ_margin_m} m) below the next organ clears the kept cane; the "
                                        f"second cut is nearer it, next_organ_margin_fallback_m "
                                        f"({p.next_organ_margin_fallback_m} m) at least")
                    nxt = min(nxt, p.next_organ_margin_fallback_m)  # the last margin searched
                    if mid_pt is None:
                        warnings.append(f"{parent.class_name} {parent.id}: the second cut would pass {max(clear, 0.0):.3f} m "
                                        f"from the kept cane, less than kept_clearance_m ({p.kept_clearance_m} m), "
                                        "anywhere in the upper half of the span"
                                        + (f" up to {nxt} m below the next organ" if nxt > 0.0 else "") + "; no second cut")
                        blocked = True
                    else:
                        specs.append((parent, mid_pt, (a, b), "parent"))
    cuts = []
    for k, (organ, straight, rng, role) in enumerate(specs):
        s, q, t, moved = _cut_on(organ, straight, rng, graph.view)
        cuts.append(Cut(point=q, axis=t, direction=pl.across(t, graph.view), kind=decision, role=role,
                        designation=f"{plant}.{number}.{k + 1}", organ=organ.id, organ_class=organ.class_name, s=s,
                        between=(float(rng[0]), float(rng[1])), order=k + 1, moved_m=moved))
    return cuts, warnings, blocked


def parent_cut_point(parent: Organ, cane: Organ, a: float, b: float, min_clearance: float, radius: float | None = None,
                     step: float = 0.001, below_next: float = 0.0,
                     fallback_below_next: float | None = None) -> tuple[np.ndarray | None, float, bool]:
    """The second cut's straight-line point on the parent, the blades' clearance from the kept cane at the span's
    midpoint and whether the point lies above ``below_next`` (the fallback's stretch).

    Fig. 5.6's midpoint between where the kept cane and the next organ up emerge (``a``, ``b``); where the parent's
    surface there comes closer than ``min_clearance`` to the kept cane (a cane leaving its parent at a shallow
    angle hugs it for a centimetre or two), the cut moves up the parent, in ``step``s, to the first point that
    clears it, in the upper half of the span (it still removes everything above the kept cane) and at least
    ``below_next`` below ``b`` (the highest such point included); where none does, the search goes on, in the same
    steps, up to ``fallback_below_next`` below ``b`` when that is given and smaller. ``None`` when no point there
    clears it."""
    mid = eq45_point(parent.point_at(a), parent.point_at(b), float(np.linalg.norm(parent.point_at(b) - parent.point_at(a))) / 2.0)
    s_mid = parent.closest(mid)[0]
    clear0 = clearance(cane, mid, radius) - parent.diameter_at(s_mid) / 2.0
    if not np.isfinite(clear0) or clear0 >= min_clearance:
        return mid, clear0, False
    margins = [below_next]
    if fallback_below_next is not None and fallback_below_next < below_next:
        margins.append(fallback_below_next)
    searched = s_mid  # the stretch up to here was searched (a margin's highest point included)
    for k, margin in enumerate(margins):
        top = b - max(0.5 * step, margin - 1e-9)  # the highest point allowed: the search ends there, not a step short
        ss = np.arange(s_mid + step, top, step)
        if top > s_mid and (len(ss) == 0 or top - ss[-1] > 1e-9):
            ss = np.append(ss, top)
        for s in ss[ss > searched]:
            q = parent.point_at(float(s))
            if clearance(cane, q, radius) - parent.diameter_at(float(s)) / 2.0 >= min_clearance:
                return q, clear0, k > 0
        searched = max(searched, top)
    return None, clear0, False


def clearance(cane: Organ, p: np.ndarray, radius: float | None = None) -> float:
    """Distance (m) from ``p`` to the surface of the kept cane, over the part of it outside its parent; ``radius``:
    the cane's near its base (default: its median radius)."""
    part = pl.after(cane.axis, cane.base_s)
    if len(part) < 2:
        part = cane.axis
    _, d, _ = pl.closest_one(part, p)
    return d - (cane.radius if radius is None else radius)


def follow_up_target(graph: PlantGraph, region: PruningRegion, decision: str,
                     config: RulesConfig | None = None) -> np.ndarray | None:
    """Where a further scan should look (the kept cane's seen end, graph frame) when the node its cut is placed
    above was not seen and the cane's seen end lies within ``placement.follow_up_within_m`` of the last node seen
    (of its base, for a base-bud cut): the cane may run on out of the views. None otherwise."""
    p = (config or RulesConfig()).placement
    if p.follow_up_within_m <= 0.0 or region.basal_cane is None or decision not in ("spur_cut", "replacement_cut",
                                                                                     "base_bud_cut"):
        return None
    cane = graph.organs[region.basal_cane]
    s_nodes = count_nodes_of(graph, cane, p)
    if decision == "base_bud_cut":
        if any(s > cane.base_s for s in s_nodes):
            return None
        last = cane.base_s
    else:
        if len(s_nodes) > p.count_nodes:
            return None
        last = s_nodes[-1] if s_nodes else cane.base_s
    return cane.end.copy() if cane.length - last < p.follow_up_within_m else None


def plan_cuts(graph: PlantGraph, region: PruningRegion, config: RulesConfig | None = None, plant: int = 1,
              number: int | None = None) -> CutPlan:
    """Decide and place the cuts of one assessed region (and say where a follow-up scan should look, if anywhere:
    ``follow_up_target``, and whether the region wants a second look: ``CutPlan.second_look``)."""
    decision, row, reason = decide(region, config)
    cuts, warnings, blocked = place_cuts_blocked(graph, region, decision, config, plant, number)
    if region.vigour_read_m is not None and region.vigour_mm is not None:
        lo, hi = region.vigour_read_m
        warnings.insert(0, f"cane {region.basal_cane}: no view saw its vigour window or the stretch above it; its "
                           f"vigour ({region.vigour_mm:.1f} mm) was read {lo:.3f}-{hi:.3f} m above its base and carried "
                           "down along its taper")
    return CutPlan(plant, region, decision, row, reason, cuts, warnings,
                   follow_up_target(graph, region, decision, config),
                   second_look=blocked and (config or RulesConfig()).placement.second_look_scale > 0.0)


# ---------------------------------------------------------------------------------------------- the stage
def region_at(graph: PlantGraph, target: np.ndarray, tolerance: float) -> Organ:
    """The region root whose origin is closest to the target along the row (the cordon's direction)."""
    target = np.asarray(target, float)
    best = None
    for root in graph.region_roots():
        d = abs(float((target - root.origin) @ graph.row))
        if best is None or d < best[0]:
            best = (d, root)
    if best is None:
        raise RegionNotFoundError("no pruning region (arm, spur or cane on the cordon) in the plant graph")
    if best[0] > tolerance:
        raise RegionNotFoundError(f"the closest pruning region (organ {best[1].id}) grows {best[0]:.3f} m along the cordon "
                                  f"from the target, more than {tolerance} m")
    return best[1]


def plan_region(fusion: FusionResult, target: np.ndarray, config: RulesConfig | None = None, *, plant: int = 1,
                number: int | None = None, neighbour_origins: Sequence[np.ndarray] = (),
                frames: Sequence[RGBDFrame] | None = None, instances_per_frame: Sequence[Sequence[Instance]] | None = None,
                intrinsics: CameraIntrinsics | None = None, target_tolerance_m: float = 0.04,
                graph: PlantGraph | None = None) -> CutPlan:
    """The rules stage for one scanned region: plant graph, assessments, decision and ordered cuts.

    ``target``: the scanned region's target point (base_link, m; the region whose origin is closest to it along
    the row is planned); ``neighbour_origins``: origins of regions known from elsewhere (e.g. the detection), used
    with those of the graph for the spacing; ``frames`` and ``instances_per_frame``: the scan's segmented views as
    given to ``fuse_views`` (for the mask-width vigour; without them the silhouette estimator is used);
    ``intrinsics``: the cameras' (default: the frames'); ``graph``: a graph already built from ``fusion``.
    Raises ``PlantGraphError`` (no cordon ...) or ``RegionNotFoundError``.
    """
    cfg = config or RulesConfig()
    if intrinsics is None and frames:
        intrinsics = frames[0].intrinsics
    g = graph if graph is not None else build_plant_graph(fusion, cfg.plant, intrinsics, cfg.vigour)
    views = None
    if frames is not None and instances_per_frame is not None:
        views = MaskViews.of_scan(frames, instances_per_frame, g.cameras)
    root = region_at(g, target, target_tolerance_m)
    roots = g.region_roots()
    region = assess_region(g, root, roots.index(root), adjacent_origins(g, root, neighbour_origins), cfg, views)
    return plan_cuts(g, region, cfg, plant, number)
