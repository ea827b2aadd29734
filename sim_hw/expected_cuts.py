"""The expert's decision and expected cuts for every pruning region of a simulated vine, and the scoring of a
perceived plan against them in the thesis' categories (Table 5.1).

**Expected decisions** are the expert's, read from the *true* geometry by ``sim_hw.expert``: code written apart
from the rules under test (``perception.rules``, which this module and ``sim_hw.expert`` never import), from the
same configured decision table and placement parameters. The true vine becomes a ``PlantGraph`` (true axes,
radii, parentage, nodes) in ``base_link``, each region is assessed from the truth (``Vine.region_truth``: location
eq. 4.1, basal cane by distance along the plant, vigour = mean true diameter over the vigour window, verticality
eq. 4.2 on the chord from where the cane emerges over ``assessment.verticality_length_m``), the first row of the
decision table it meets decides, and ``sim_hw.expert.expert_cuts`` places the cuts. Canes growing within
``basal_tie_m`` (along the plant) of the closest one are equally basal to an expert: each gives an alternative
expected plan, and a perceived plan may match any of them.

**The expert's tolerance** (``sim.expert``, ``ExpertConfig``): the table's thresholds are sharp, the expert's hand
measurements are not. Where a true measurement lies within the tolerance of its threshold (a vigour within 0.25 mm
of the band's edge, a verticality angle within 1 deg of its alpha, a new region's spacing within 3 mm of the
threshold), the decision the other side of it is an alternative plan too, and where a second cut's span lies
within 2 mm above ``min_parent_span_m`` the same cuts without that second cut are (it becomes optional). Each such
plan says why (``ExpectedRegion.within``); ``score_region(..., strict=True)`` leaves them out.

**YAML vines may state the expert's decision** (``regions:``, documented in ``examples/vines/README.md``); a
stated decision, basal cane or list of cuts overrides the derived one for that region.

**Scoring** (``score_region``): a perceived cut is *placed right* when the true organ nearest to it is the expected
organ (or it lies inside the expected organ's wood: canes generated from their parent's axis can meet at their base,
where the neighbour's surface can be the nearer one even to the expected point itself), its arc length along
that organ lies between the expected bounds (for the kept cane: between node N and node N + 1, or above node N
when the true cane has no node N + 1; for a base-bud cut: between where the cane emerges and its first node, or
above where it emerges when it has none), and it is within ``tolerance_m`` (10 mm) of the expected point. Then, per region:

- ``correct_cut``: the decision is the expected one and every expected cut is matched, in order, by a cut placed
  right (an *optional* second cut, on a parent that extends less than ``min_parent_span_m`` above the kept cane,
  may be made or not);
- ``incorrect_case``: a different decision (the system cut something else);
- ``incorrect_cane``: the decision is right, the first cut is on another organ (the wrong cane is kept);
- ``incorrect_length``: the decision is right, the first cut is on the right organ but not between the right
  nodes or too far from the expected point;
- ``incomplete_pruning``: no plan, no cut, or the first cut right but a second cut missing, misplaced or extra
  (a person can finish the region).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.cut import Cut
from perception import polyline as pl
from perception.plant_graph import graph_from_organs
from perception.plant_types import DECISIONS, CutPlan, Organ, PlantGraph, PruningRegion
from perception.rules_config import RulesConfig
from sim_hw.config import ExpertConfig
from sim_hw.expert import (
    chord_verticality,
    expert_cuts,
    neighbour_origins,
    optional_parent_cut,
    readings_within,
    table_decision,
)
from sim_hw.vine import RegionTruth, TruthParams, Vine, VineError
from sim_hw.vine_yaml import read_vine_data

CATEGORIES: tuple[str, ...] = ("correct_cut", "incorrect_length", "incorrect_cane", "incorrect_case", "incomplete_pruning")


def truth_params_for(rules: RulesConfig) -> TruthParams:
    """The simulator's truth thresholds taken from the rules' (the expert uses the same angles and window)."""
    a, v = rules.assessment, rules.vigour
    return TruthParams(a.alpha_dorsal_deg, a.alpha_ventral_deg, a.alpha_lateral_deg, a.alpha_cross_deg, v.from_m, v.to_m)


def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.asarray(p, float) @ T[:3, :3].T + T[:3, 3]


def buried_nodes(vine: Vine, poke_m: float = 0.002) -> set[int]:
    """Nodes whose swelling does not come out of the wood of their cane's parent by ``poke_m``: where the
    generator starts a cane inside its spur, its first nodes can lie inside the spur. No one can see or keep
    them; they are not count nodes."""
    out = set()
    for n in vine.of_kind("node"):
        cane = vine.organs[n.parent]  # type: ignore[index]
        if cane.parent is None:
            continue
        par = vine.organs[cane.parent]
        centre = n.points[len(n.points) // 2]
        s, d, _ = pl.closest_one(par.points, centre)
        r_par = float(np.interp(s, pl.arc_lengths(par.points), par.radii))
        if d + float(np.max(n.radii)) < r_par + poke_m:
            out.add(n.id)
    return out


def truth_graph(vine: Vine, T_world_base: np.ndarray) -> PlantGraph:
    """The true vine as a ``PlantGraph`` in ``base_link`` (no points: measurements come from the truth), without
    its buried nodes (``buried_nodes``)."""
    T = np.linalg.inv(np.asarray(T_world_base, float))
    hidden = buried_nodes(vine)
    organs = [Organ(o.id, o.kind, _apply(T, o.points), 2.0 * o.radii, o.parent, float(o.parent_s))
              for o in vine.organs.values() if o.id not in hidden]
    R = T[:3, :3]
    return graph_from_organs(organs, up=R @ np.array([0.0, 0.0, 1.0]), row=R @ np.array([1.0, 0.0, 0.0]),
                             view=R @ np.array([0.0, 1.0, 0.0]))


# ---------------------------------------------------------------------------------------------- expected plans
@dataclass
class ExpectedRegion:
    """The expert's view of one region: alternative plans (the first is the primary), optional cuts, the truth."""

    index: int
    root: int
    truth: RegionTruth
    plans: list[CutPlan]
    optionals: list[list[Cut]] = field(default_factory=list)  # per plan: the cuts it may make or not
    within: list[list[str]] = field(default_factory=list)  # per plan: why the expert's tolerance allows it (strict: [])
    source: str = "table"  # table / yaml

    def __post_init__(self) -> None:
        self.optionals += [[] for _ in range(len(self.plans) - len(self.optionals))]
        self.within += [[] for _ in range(len(self.plans) - len(self.within))]

    @property
    def decision(self) -> str:
        return self.plans[0].decision

    @property
    def optional(self) -> list[Cut]:
        """The primary plan's optional cuts."""
        return self.optionals[0] if self.optionals else []

    def strict(self) -> list[int]:
        """Indices of the plans the table's own side of every threshold gives (no tolerance used)."""
        return [k for k, w in enumerate(self.within) if not w]

    def to_json(self) -> dict:
        return {"index": self.index, "root": self.root, "source": self.source, "decision": self.decision,
                "alternatives": [{"basal_cane": p.region.basal_cane, "decision": p.decision,
                                  "cuts": [c.to_json() for c in p.cuts], "optional": [c.to_json() for c in o],
                                  "within_tolerance": w}
                                 for p, o, w in zip(self.plans, self.optionals, self.within, strict=True)]}


def true_vigour_mm(vine: Vine, graph: PlantGraph, cane: int, cfg: RulesConfig) -> float:
    """True mean diameter (mm) of a cane over the vigour window (from where it leaves its parent)."""
    b = graph.organs[cane].base_s
    return 1000.0 * vine.organs[cane].mean_diameter(b + cfg.vigour.from_m, b + cfg.vigour.to_m)


def _true_region(vine: Vine, graph: PlantGraph, truth: RegionTruth, basal: int | None, neighbours: list[np.ndarray],
                 cfg: RulesConfig) -> PruningRegion:
    a = cfg.assessment
    root = graph.organs[truth.root]
    parent = vertical = ratios = vig = growth = None
    if basal is not None:
        c = graph.organs[basal]
        parent = graph.organs[c.parent].class_name  # type: ignore[index]
        vertical, ratios = chord_verticality(graph, c, a.verticality_length_m, a.alpha_lateral_deg, a.alpha_cross_deg)
        vig = true_vigour_mm(vine, graph, basal, cfg)
        growth = "up" if float((c.end - c.origin) @ graph.up) >= 0 else "down"
    sp = None
    if neighbours:
        d = [float(np.linalg.norm(root.origin - n)) for n in neighbours]
        sp = min(d) if a.spacing_aggregate == "min" else max(d)
    return PruningRegion(
        index=truth.index, root=truth.root, root_class=root.class_name, cordon=truth.cordon, origin=root.origin.copy(),
        cordon_s=root.parent_s, location=truth.location, canes=list(truth.canes), basal_cane=basal, basal_parent=parent,
        new=parent == "cordon", replacement=parent == "arm", growth=growth, vertical=vertical, verticality=ratios,
        vigour_mm=vig, vigour_mm_baseline=vig, spacing_m=sp, vigour_estimator="truth",
        vigour_in_band=None if vig is None else bool(a.vigour_band_mm[0] <= vig <= a.vigour_band_mm[1]),
        too_close=bool(sp is not None and sp < a.spacing_threshold_m))


def expected_regions(vine: Vine, T_world_base: np.ndarray, config: RulesConfig | None = None, plant: int = 1,
                     basal_tie_m: float = 0.005, overrides: dict[int, dict] | None = None,
                     expert: ExpertConfig | None = None) -> list[ExpectedRegion]:
    """The expected decision and cuts of every region of ``vine`` (module docstring); positions in base_link.

    ``overrides``: per region root id, the expert's statement read from a YAML vine (``read_regions``); a stated
    region has no tolerance plans. ``expert``: the expert's tolerance (default ``ExpertConfig()``).
    """
    cfg = config or RulesConfig()
    tol = expert or ExpertConfig()
    graph = truth_graph(vine, T_world_base)
    truths = vine.region_truth(truth_params_for(cfg))
    out = []
    for t in truths:
        root = graph.organs[t.root]
        neighbours = neighbour_origins(graph, root)
        number = t.index + 1
        ov = (overrides or {}).get(t.root, {})
        if "basal_cane" in ov:
            cands = [ov["basal_cane"]]
        elif t.canes:
            dist = {c: graph.plant_distance(c) for c in t.canes}
            lo = min(dist.values())
            cands = [c for c in t.canes if dist[c] <= lo + basal_tie_m]
            cands.sort(key=lambda c: (dist[c], c))
        else:
            cands = [None]
        exp = ExpectedRegion(t.index, t.root, t, [], source="yaml" if ov else "table")
        for basal in cands:
            region = _true_region(vine, graph, t, basal, neighbours, cfg)
            decision, row, reason = table_decision(region, cfg.decision_table)
            if "decision" in ov:
                decision, row, reason = ov["decision"], -1, "stated in the vine file"
            cuts = expert_cuts(graph, region, decision, cfg.placement, plant, number)
            if "cuts" in ov:
                cuts = _stated_cuts(graph, ov["cuts"], decision, plant, number)
            optional = [] if "cuts" in ov else optional_parent_cut(graph, region, decision, cuts, plant, number)
            _add_plan(exp, CutPlan(plant, region, decision, row, reason, cuts), optional, [])
        if not ov:
            _add_tolerance_plans(exp, graph, cfg, tol, plant, number)
        out.append(exp)
    return out


def _add_plan(exp: ExpectedRegion, plan: CutPlan, optional: list[Cut], within: list[str]) -> None:
    exp.plans.append(plan)
    exp.optionals.append(optional)
    exp.within.append(within)


def _add_tolerance_plans(exp: ExpectedRegion, graph: PlantGraph, cfg: RulesConfig, tol: ExpertConfig, plant: int,
                         number: int) -> None:
    """The plans an expert measuring by hand could also make (``ExpertConfig``): another decision where a
    measurement lies within the tolerance of its threshold (``readings_within``), and, where a second cut's span
    lies within ``span_tolerance_m`` above ``min_parent_span_m``, the same cuts with that second cut optional."""
    seen = {(p.region.basal_cane, p.decision) for p in exp.plans}
    for k in exp.strict():
        base = exp.plans[k]
        for region, reasons in readings_within(base.region, cfg.assessment, tol):
            decision, row, reason = table_decision(region, cfg.decision_table)
            if (region.basal_cane, decision) in seen:
                continue
            seen.add((region.basal_cane, decision))
            cuts = expert_cuts(graph, region, decision, cfg.placement, plant, number)
            _add_plan(exp, CutPlan(plant, region, decision, row, reason, cuts),
                      optional_parent_cut(graph, region, decision, cuts, plant, number), reasons)
    for k in range(len(exp.plans)):
        plan = exp.plans[k]
        parent = next((c for c in plan.cuts if c.role == "parent"), None)
        if parent is None:
            continue
        span = max(parent.between) - min(parent.between)
        if span - cfg.placement.min_parent_span_m >= tol.span_tolerance_m:
            continue
        kept = [c for c in plan.cuts if c is not parent]
        why = (f"the second cut's span {1000 * span:.1f} mm within {1000 * tol.span_tolerance_m:.1f} mm of "
               f"min_parent_span_m: the second cut may be made or not")
        _add_plan(exp, dataclasses.replace(plan, cuts=kept), [dataclasses.replace(parent, order=len(kept) + 1)],
                  [*exp.within[k], why])


def _stated_cuts(graph: PlantGraph, stated: list[dict], decision: str, plant: int, number: int) -> list[Cut]:
    cuts = []
    for k, c in enumerate(stated):
        o = graph.organs[c["organ"]]
        s = float(c["at_m"])
        lo, hi = c.get("between_m", (s, s))
        t = o.tangent_at(s)
        role = c.get("role") or ("clean" if decision == "clean_cut" else "parent" if k > 0 else
                                 "base_bud" if decision == "base_bud_cut" else "kept_cane")
        cuts.append(Cut(o.point_at(s), t, designation=f"{plant}.{number}.{k + 1}", kind=decision, role=role,
                        organ=o.id, organ_class=o.class_name, direction=pl.across(t, graph.view), s=s,
                        between=(float(lo), float(hi)), order=k + 1))
    return cuts


# ---------------------------------------------------------------------------------------------- YAML statements
def read_regions(data: Any, vine: Vine, name: str = "vine") -> dict[int, dict]:
    """Validate the optional ``regions:`` list of a YAML vine (format in ``examples/vines/README.md``) against the
    vine; returns the statements by region root id. Errors name the entry and the field."""
    raw = (data or {}).get("regions") if isinstance(data, dict) else None
    if raw is None:
        return {}
    if not isinstance(raw, list):
        raise VineError(f"{name}.regions: expected a list of regions")
    roots = {r.id for r in vine.region_roots()}
    out: dict[int, dict] = {}
    for i, entry in enumerate(raw):
        where = f"{name}.regions[{i}]"
        root = _region_root(entry, where, roots, out)
        st: dict = {}
        if "decision" in entry:
            if entry["decision"] not in DECISIONS:
                raise VineError(f"{where}.decision: expected one of {', '.join(DECISIONS)}, got {entry['decision']!r}")
            st["decision"] = entry["decision"]
        sub = {root, *vine.descendants(root)}
        if "basal_cane" in entry:
            b = entry["basal_cane"]
            if b not in sub or vine.organs[b].kind != "cane":
                raise VineError(f"{where}.basal_cane: {b!r} is not a cane of region {root}")
            st["basal_cane"] = b
        if "cuts" in entry:
            st["cuts"] = _read_cuts(entry["cuts"], where, vine, sub, root, st)
        out[root] = st
    return out


def _region_root(entry: Any, where: str, roots: set[int], out: dict[int, dict]) -> Any:
    """A regions: entry's root id, checked: a mapping of known keys naming a region root not stated before."""
    if not isinstance(entry, dict):
        raise VineError(f"{where}: expected a mapping with root and decision, basal_cane or cuts")
    unknown = set(entry) - {"root", "decision", "basal_cane", "cuts", "note"}
    if unknown:
        raise VineError(f"{where}: unknown key(s) {sorted(unknown)}")
    root = entry.get("root")
    if root not in roots:
        raise VineError(f"{where}.root: {root!r} is not the id of a region root (an arm, spur or cane on the cordon; "
                        f"this vine has {sorted(roots)})")
    if root in out:
        raise VineError(f"{where}.root: region {root} is stated twice")
    return root


def _read_cuts(cuts: Any, where: str, vine: Vine, sub: set[int], root: Any, st: dict) -> list[dict]:
    """A region's stated cuts list in cut order, checked; every decision but no_cut needs at least one cut."""
    if not isinstance(cuts, list):
        raise VineError(f"{where}.cuts: expected a list of {{organ, at_m}} in cut order")
    parsed = []
    for k, c in enumerate(cuts):
        w = f"{where}.cuts[{k}]"
        parsed.append(_read_cut(c, w, vine, sub, root))
    if not parsed and st.get("decision") not in ("no_cut", None):
        raise VineError(f"{where}.cuts: a {st.get('decision')} needs at least one cut")
    return parsed


def _read_cut(c: Any, w: str, vine: Vine, sub: set[int], root: Any) -> dict:
    """One stated cut {organ, at_m, between_m, role}, checked against the region's arms, spurs and canes."""
    if not isinstance(c, dict) or set(c) - {"organ", "at_m", "between_m", "role"}:
        raise VineError(f"{w}: expected a mapping with organ, at_m and optionally between_m, role")
    o = c.get("organ")
    if o not in sub or vine.organs[o].kind == "node":
        raise VineError(f"{w}.organ: {o!r} is not an arm, spur or cane of region {root}")
    at = c.get("at_m")
    length = vine.organs[o].length
    if not isinstance(at, int | float) or isinstance(at, bool) or not 0.0 <= at <= length:
        raise VineError(f"{w}.at_m: expected an arc length in [0, {length:.3f}] m, got {at!r}")
    item = {"organ": o, "at_m": float(at)}
    if "between_m" in c:
        b = c["between_m"]
        if (not isinstance(b, list) or len(b) != 2 or not all(isinstance(v, int | float) for v in b)
                or not b[0] <= at <= b[1]):
            raise VineError(f"{w}.between_m: expected [lo, hi] (m) around at_m, got {b!r}")
        item["between_m"] = (float(b[0]), float(b[1]))
    if "role" in c:
        if c["role"] not in ("kept_cane", "base_bud", "parent", "clean"):
            raise VineError(f"{w}.role: expected kept_cane, base_bud, parent or clean, got {c['role']!r}")
        item["role"] = c["role"]
    return item


def stated_regions(vine_spec: str | None, vine: Vine) -> dict[int, dict]:
    """The expert's statements (``read_regions``) of the YAML vine ``vine_spec`` names (a path), checked against
    ``vine``; none for a procedural vine (None or ``procedural:SEED``)."""
    if not vine_spec or str(vine_spec).startswith("procedural:"):
        return {}
    p = Path(vine_spec)
    return read_regions(read_vine_data(p), vine, p.stem)


def expected_for_file(path: str | Path, vine: Vine, T_world_base: np.ndarray, config: RulesConfig | None = None,
                      plant: int = 1) -> list[ExpectedRegion]:
    """Expected regions of a YAML vine file, with its ``regions:`` statements applied."""
    p = Path(path)
    data = read_vine_data(p)
    return expected_regions(vine, T_world_base, config, plant, overrides=read_regions(data, vine, p.stem))


# ---------------------------------------------------------------------------------------------- scoring
@dataclass
class CutCheck:
    """Where a perceived cut landed on the true vine, against one expected cut."""

    organ: int | None  # nearest true organ (a node counts as its cane)
    s: float
    error_m: float
    right_organ: bool
    between: bool
    tolerance_m: float = 0.01

    @property
    def placed_right(self) -> bool:
        return self.right_organ and self.between and self.error_m <= self.tolerance_m

    def to_json(self) -> dict:
        return {"organ": self.organ, "s_m": round(self.s, 4), "error_mm": round(1000.0 * self.error_m, 2),
                "right_organ": self.right_organ, "between": self.between, "placed_right": self.placed_right}


def nearest_organ(vine: Vine, point_world: np.ndarray) -> tuple[int | None, float, float]:
    """(organ id, arc length along it, distance from its surface) of the true organ nearest to a point."""
    best: tuple[int | None, float, float] = (None, 0.0, np.inf)
    for o in vine.organs.values():
        if o.kind == "node":
            continue
        s, d, _ = pl.closest_one(o.points, point_world)
        gap = d - float(np.interp(s, pl.arc_lengths(o.points), o.radii))
        if gap < best[2]:
            best = (o.id, s, gap)
    return best


def inside_organ(vine: Vine, organ: int, point_world: np.ndarray) -> bool:
    """Whether a point lies inside the wood of a true organ (within its radius of its axis)."""
    o = vine.organs[organ]
    s, d, _ = pl.closest_one(o.points, point_world)
    return bool(d <= float(np.interp(s, pl.arc_lengths(o.points), o.radii)))


def check_cut(vine: Vine, T_world_base: np.ndarray, perceived: Cut, expected: Cut, tolerance_m: float = 0.01,
              slack_m: float = 0.0) -> CutCheck:
    """Where ``perceived`` landed, judged against ``expected`` (module docstring); ``slack_m`` widens the bounds."""
    p = _apply(np.asarray(T_world_base, float), perceived.point)
    organ, _, _ = nearest_organ(vine, p)
    if organ != expected.organ and expected.organ in vine.organs and inside_organ(vine, expected.organ, p):
        organ = expected.organ  # in the expected organ's wood, where a neighbour's overlaps it (canes of one spur)
    e = _apply(np.asarray(T_world_base, float), expected.point)
    s = pl.closest_one(vine.organs[organ].points, p)[0] if organ is not None else 0.0
    lo, hi = min(expected.between), max(expected.between)
    return CutCheck(organ, s, float(np.linalg.norm(p - e)), organ == expected.organ, lo - slack_m <= s <= hi + slack_m,
                    tolerance_m)


def _score_against(plan: CutPlan, exp: CutPlan, optional: list[Cut], vine: Vine, T: np.ndarray,
                   tol: float) -> tuple[str, list[dict]]:
    checks: list[dict] = []
    if plan.decision != exp.decision:
        return "incorrect_case", checks
    if not exp.cuts:
        return ("correct_cut" if not plan.cuts else "incomplete_pruning"), checks
    if not plan.cuts:
        return "incomplete_pruning", checks
    first = check_cut(vine, T, plan.cuts[0], exp.cuts[0], tol)
    checks.append(first.to_json())
    if not first.right_organ:
        return "incorrect_cane", checks
    if not first.placed_right:
        return "incorrect_length", checks
    rest_p, rest_e = plan.cuts[1:], exp.cuts[1:]
    ok = True
    for k, e in enumerate(rest_e):
        if k >= len(rest_p):
            ok = False
            break
        c = check_cut(vine, T, rest_p[k], e, tol)
        checks.append(c.to_json())
        ok &= c.placed_right
    extra = rest_p[len(rest_e):]
    for k, p in enumerate(extra):
        if k < len(optional):
            c = check_cut(vine, T, p, optional[k], tol)
            checks.append(c.to_json())
            ok &= c.right_organ and c.between
        else:
            ok = False
    return ("correct_cut" if ok else "incomplete_pruning"), checks


def score_region(expected: ExpectedRegion, plan: CutPlan | None, vine: Vine, T_world_base: np.ndarray,
                 tolerance_m: float = 0.01, strict: bool = False) -> tuple[str, dict]:
    """The Table 5.1 category of a perceived plan (None: no plan) and the details of the judgement: which
    expected plan it was judged against (``alternative``), the cut checks, and where that plan is one the
    expert's tolerance allows, why (``within_tolerance``). ``strict``: only the table's own side of every
    threshold (no tolerance plans)."""
    if plan is None or plan.decision == "no_cut" and expected.decision != "no_cut" or (
            not plan.cuts and expected.plans[0].cuts):
        return "incomplete_pruning", {"alternative": 0, "checks": []}
    ks = expected.strict() if strict else list(range(len(expected.plans)))
    best: tuple[str, int, list[dict]] | None = None
    for k in ks:
        cat, checks = _score_against(plan, expected.plans[k], expected.optionals[k], vine, T_world_base, tolerance_m)
        if best is None or (cat == "correct_cut" and best[0] != "correct_cut"):
            best = (cat, k, checks)
    assert best is not None
    # Among alternatives, report the one whose kept cane the plan chose when none is correct.
    if best[0] != "correct_cut" and len(ks) > 1 and plan.cuts:
        organ, _, _ = nearest_organ(vine, _apply(np.asarray(T_world_base, float), plan.cuts[0].point))
        for k in ks:
            exp = expected.plans[k]
            if exp.cuts and exp.cuts[0].organ == organ:
                cat, checks = _score_against(plan, exp, expected.optionals[k], vine, T_world_base, tolerance_m)
                best = (cat, k, checks)
                break
    details: dict = {"alternative": best[1], "checks": best[2]}
    if expected.within[best[1]]:
        details["within_tolerance"] = expected.within[best[1]]
    return best[0], details


def strict_category(expected: ExpectedRegion, plan: CutPlan | None, vine: Vine, T_world_base: np.ndarray,
                    category: str, tolerance_m: float = 0.01) -> str:
    """The strict category of a plan whose ``score_region`` category is ``category``: the same where the region
    has no plan the expert's tolerance allows, scored again on the strict plans alone where it has."""
    if not any(expected.within):
        return category
    return score_region(expected, plan, vine, T_world_base, tolerance_m, strict=True)[0]
