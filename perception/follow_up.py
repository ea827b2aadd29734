"""What a follow-up scan adds to a region's plant graph: the kept cane beyond its seen end, with its nodes.

The thesis' square scan of a region can leave the basal cane's node N + 1 out of its views: the cane runs on past
the top of the images (an arm lifts its canes 10-20 cm higher than a spur). The rules then fall back to eq. 4.5's
``d`` above node N (``CutPlan.follow_up`` asks for a further look). ``extend_cane(graph, cane_id, other)`` takes
the graph fused from both scans (``other``), finds the organ in it that continues the cane, and adds to ``graph``
its axis (and diameters) beyond the cane's seen end and the nodes it holds past the last node the first scan saw.
Everything else of ``graph`` is left as it was: the region's assessments and decision (vigour, verticality,
basal cane) stay those of the thesis' scan, which looks at the region's base; only the kept cane's cut moves.
"""

from __future__ import annotations

import numpy as np

from perception import polyline as pl
from perception.plant_types import CutPlan, Organ, PlantGraph
from perception.rules import plan_cuts
from perception.rules_config import RulesConfig


def continuation(graph: PlantGraph, cane_id: int, other: PlantGraph, overlap_m: float = 0.03,
                 tolerance_m: float = 0.008) -> Organ | None:
    """The cane of ``other`` whose axis runs along the last ``overlap_m`` of cane ``cane_id`` of ``graph`` (the
    median distance of those axis points within ``tolerance_m``; the closest when several), or None."""
    cane = graph.organs[cane_id]
    ss = np.linspace(max(cane.base_s, cane.length - overlap_m), cane.length, 7)
    pts = pl.points_at(cane.axis, ss)
    best: tuple[float, Organ] | None = None
    for o in other.of_class("cane"):
        if len(o.axis) < 2:
            continue
        d = float(np.median([o.closest(p)[1] for p in pts]))
        if d <= tolerance_m and (best is None or d < best[0]):
            best = (d, o)
    return None if best is None else best[1]


def extend_cane(graph: PlantGraph, cane_id: int, other: PlantGraph, node_merge_m: float = 0.02,
                overlap_m: float = 0.03, tolerance_m: float = 0.008) -> list[str]:
    """Extend cane ``cane_id`` of ``graph`` (in place) with its continuation in ``other`` (module docstring):
    the continuation's axis vertices beyond the point nearest the cane's seen end, and its nodes lying more than
    ``node_merge_m`` beyond the last node of the cane in ``graph`` (arc lengths carried over: along the cane up to
    its seen end, then along the continuation). Returns what it did, as messages (none found: one saying so)."""
    if cane_id not in graph.organs or graph.organs[cane_id].class_name != "cane":
        raise ValueError(f"cane_id: organ {cane_id} is not a cane of the graph")
    cane = graph.organs[cane_id]
    cont = continuation(graph, cane_id, other, overlap_m, tolerance_m)
    if cont is None:
        return [f"cane {cane_id}: the follow-up scan shows no cane continuing it"]
    length = cane.length
    s_end = cont.closest(cane.end)[0]
    cum = pl.arc_lengths(cont.axis)
    beyond = cum > s_end + 1e-3
    added_m = 0.0
    if beyond.any():
        cane.axis = np.vstack([cane.axis, cont.axis[beyond]])
        cane.diameters = np.concatenate([cane.diameters, cont.diameters[beyond]])
        added_m = cane.length - length
    mine = [n.parent_s for n in graph.nodes_of(cane_id)]
    last = max(mine) if mine else cane.base_s
    new_id = max(graph.organs) + 1
    added = []
    for n in other.nodes_of(cont.id):
        s = length + (n.parent_s - s_end) if n.parent_s >= s_end else cane.closest(cont.point_at(n.parent_s))[0]
        if s <= last + node_merge_m or s > cane.length + 1e-9:
            continue
        t, c = cane.tangent_at(s), cane.point_at(s)
        # (its points stay with ``other``: their view indices are the fused scans', not ``graph``'s)
        graph.organs[new_id] = Organ(new_id, "node", np.array([c - 0.004 * t, c + 0.004 * t]), n.diameters.copy(),
                                     parent=cane_id, parent_s=float(s), instances=n.instances, score=n.score,
                                     views=n.views)
        added.append(round(float(s), 4))
        last, new_id = s, new_id + 1
    return [f"cane {cane_id}: the follow-up scan extends it by {added_m:.3f} m (organ {cont.id} of the follow-up graph)"
            + (f" and adds nodes at s = {added} m" if added else ", no node beyond the last seen")]


def replan_with_follow_up(graph: PlantGraph, plan: CutPlan, other: PlantGraph, config: RulesConfig | None = None,
                          number: int | None = None) -> CutPlan:
    """``plan`` placed again after its basal cane was extended from ``other`` (``extend_cane``; ``graph`` is
    changed in place): the same region, assessments and decision, the cuts placed anew, the extension's message
    first among the warnings, and no further ``follow_up`` or ``second_look``; ``number``: the region's number in
    the designations (as given to ``plan_region``). A plan without a basal cane comes back unchanged."""
    if plan.region.basal_cane is None:
        return plan
    msgs = extend_cane(graph, plan.region.basal_cane, other, (config or RulesConfig()).plant.node_merge_m)
    new = plan_cuts(graph, plan.region, config, plan.plant, number)
    new.warnings = msgs + new.warnings
    new.follow_up, new.second_look = None, False
    return new
