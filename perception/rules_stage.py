"""The rules stage: the plant model and the agronomic rules on one region's fused cloud, as the mission calls them.

It returns a typed ``RulesOutcome`` (the decision, the cuts with their windows, what else the scan showed); the
mission's ``ApplyRules`` leaf turns it into the cuts the tree executes."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from core.cut import Cut
from perception.follow_up import replan_with_follow_up
from perception.measurements import kept_surface_points, organ_surface_points, removed_surface_points
from perception.plant_graph import build_plant_graph
from perception.plant_types import CutPlan, PlantGraph, PlantGraphError
from perception.rules import RegionNotFoundError, plan_region

DUPLICATE = "duplicate"
# the organs the plant graph adds to the planning scene all round: the cameras see their front halves, and the jaws
# reaching round a cane near the cordon meet the cordon's underside and back as well as the neighbours' backs
VOLUME_CLASSES = ("cordon", "arm", "spur", "cane")
# how far round a cut the model's kept wood is handed to the planning scene: the perceived wood nearer to it than to
# what the cut removed stays when the cut forgets what fell (as far as the removed part's neighbours lie)
KEEPS_RADIUS_M = 0.12


@dataclass
class RulesOutcome:
    """What the rules stage says of one region.

    ``decision``: the region's decision (``duplicate`` for a region already planned); ``cuts``: its cuts in execution
    order, each with its ``window`` and what it ``removes``; ``discovered``: (class, origin) of the region roots the
    scan's plant graph holds that no detection accounts for; ``volume_points``: the plant graph's cordon, arms, spurs
    and canes all round (base_link, N x 3; the cameras saw their front halves); ``follow_up``: where a follow-up scan
    should look (base_link), or None; ``second_look``: the factor a second look's pattern should be widened by, or
    None; ``note``: what a follow-up changed ("" otherwise)."""

    decision: str
    cuts: list[Cut] = field(default_factory=list)
    discovered: list[tuple[str, np.ndarray]] = field(default_factory=list)
    volume_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    follow_up: np.ndarray | None = None
    second_look: float | None = None
    note: str = ""


class RulesStage:
    """The plant model and the agronomic rules on a region's fused cloud:
    ``(fusion, region, regions, views=None) -> RulesOutcome``; ``views``: the scan's (frames,
    instances per frame), with which the vigour is measured on the masks. Keeps each region's ``CutPlan`` in
    ``plans`` (by region id) for the report and the evaluation. A cloud the rules cannot read (no cordon,
    the region not found in it) raises ValueError, which the tree records as ``no_valid_cut``. A region whose
    fused root grows within ``mission.duplicate_region_m`` of a region already planned is the same region
    detected twice: the decision is ``duplicate``, with no cuts (it was pruned, or is being pruned, once).
    The outcome's ``discovered`` regions join the mission's regions, its ``volume_points`` the planning scene;
    its ``follow_up`` is ``CutPlan.follow_up``, and ``follow_up_of(fusion, region)`` places that region's cuts again
    from the fusion of both scans (``perception.follow_up``); its ``second_look`` is
    ``rules.placement.second_look_scale`` when the plan asks for one (``CutPlan.second_look``): the tree scans again
    and calls the stage on both scans' fusion. Each cut's ``window`` is ``cut_window`` with
    ``mission.cut_window_margin_m``, its ``removes`` the plant model's surface of what it cuts off."""

    def __init__(self, config, intrinsics=None, plant: int = 1) -> None:
        self.config = config
        self.intrinsics = intrinsics
        self.plant = plant
        self.plans: dict[int, CutPlan] = {}
        self.duplicates: dict[int, int] = {}  # region id -> the region it duplicates
        self.last_graph: tuple[int, PlantGraph] | None = None  # (region id, the plant graph its plan was made on)
        self.last: RulesOutcome | None = None  # the last call's outcome (None after a cloud it could not read), for reports

    def neighbours(self, origin: np.ndarray, region, regions) -> list[np.ndarray]:
        """The other regions' origins for the spacing (eq. 4.4): the fused origin of those already planned, the
        detected one of the others, without those within ``mission.region_match_m`` of this region's fused origin
        (the same region detected again, its detection a few cm off: a real neighbour that close is in this
        scan's plant graph, which the spacing also uses)."""
        out = []
        for r in regions:
            if r.id == region.id or r.id in self.duplicates:
                continue
            p = self.plans[r.id].region.origin if r.id in self.plans else np.asarray(r.origin, float)
            if float(np.linalg.norm(p - origin)) > self.config.mission.region_match_m:
                out.append(p)
        return out

    def undetected_roots(self, graph, origin: np.ndarray, region, regions) -> list[tuple[str, np.ndarray]]:
        """(class, origin) of the region roots of this scan's plant graph that no detection accounts for: within
        ``mission.found_region_radius_m`` of the scan's target (well inside the views), farther than
        ``duplicate_region_m`` from every planned region's fused origin (this one's included) and than half of
        ``region_match_m`` from every detected origin (detections are a few cm off)."""
        m = self.config.mission
        fused = [origin] + [p.region.origin for p in self.plans.values()]
        detected = [np.asarray(r.origin, float) for r in regions]
        out: list[tuple[str, np.ndarray]] = []
        for root in graph.region_roots():
            o = np.asarray(root.origin, float)
            if float(np.linalg.norm(o - np.asarray(region.target, float))) > m.found_region_radius_m:
                continue
            if any(float(np.linalg.norm(o - f)) < m.duplicate_region_m for f in fused + [p for _, p in out]):
                continue
            if any(float(np.linalg.norm(o - d)) < m.region_match_m / 2.0 for d in detected):
                continue
            out.append((root.class_name, o))
        return out

    def __call__(self, fusion, region, regions, views=None) -> RulesOutcome:
        frames, instances = views if views is not None else (None, None)
        rules, mission = self.config.rules, self.config.mission
        try:
            graph = build_plant_graph(fusion, rules.plant, self.intrinsics, rules.vigour)
            volume = organ_surface_points(graph, step_m=0.002, classes=VOLUME_CLASSES)

            def plan_with(neighbours: list[np.ndarray]) -> CutPlan:
                return plan_region(fusion, region.target, rules, plant=self.plant, number=region.id,
                                   neighbour_origins=neighbours, intrinsics=self.intrinsics, frames=frames,
                                   instances_per_frame=instances, target_tolerance_m=mission.region_match_m, graph=graph)

            alone = plan_with([])
            plan = plan_with(self.neighbours(alone.region.origin, region, regions))
        except (PlantGraphError, RegionNotFoundError) as e:
            self.last = None
            raise ValueError(f"rules: {e}") from None
        self.last = self._decide(region, regions, graph, plan, volume)
        return self.last

    def _decide(self, region, regions, graph: PlantGraph, plan: CutPlan, volume: np.ndarray) -> RulesOutcome:
        """The outcome of a plan: ``duplicate`` when its fused root is a region already planned, else its cuts."""
        rules = self.config.rules
        discovered = self.undetected_roots(graph, plan.region.origin, region, regions)
        same = [rid for rid, p in self.plans.items() if rid != region.id
                and float(np.linalg.norm(p.region.origin - plan.region.origin)) < self.config.mission.duplicate_region_m]
        if same:  # detected twice (e.g. as a spur and as a cane on the cordon): pruned once, when first planned
            self.duplicates[region.id] = same[0]
            return RulesOutcome(DUPLICATE, discovered=discovered, volume_points=volume)
        self.plans[region.id], self.last_graph = plan, (region.id, graph)
        return RulesOutcome(plan.decision, self.windowed_cuts(graph, plan), discovered=discovered, volume_points=volume,
                            follow_up=plan.follow_up,
                            second_look=rules.placement.second_look_scale if plan.second_look else None)

    def windowed_cuts(self, graph: PlantGraph, plan: CutPlan) -> list[Cut]:
        """The plan's cuts with the window they may slide in (``cut_window``) and what they remove."""
        margin = self.config.mission.cut_window_margin_m
        return [replace(c, window=cut_window(c, margin), removes=_removes_points(graph, c), keeps=_keeps_points(graph, c))
                for c in plan.cuts]

    def follow_up_of(self, fusion, region) -> RulesOutcome:
        """The outcome of ``region`` placed again from ``fusion``, the cloud of its first scan and of the follow-up
        scan together: its basal cane is extended from that cloud's plant graph beyond where the first scan saw it
        end, and its cuts placed anew (the decision stays the first scan's; ``note`` says what changed). Raises
        ValueError when the region is not the one planned last or the cloud holds no plant graph."""
        if self.last_graph is None or self.last_graph[0] != region.id or region.id not in self.plans:
            raise ValueError(f"rules: follow-up of region {region.id}, which is not the region planned last")
        rules = self.config.rules
        try:
            other = build_plant_graph(fusion, rules.plant, self.intrinsics, rules.vigour)
        except PlantGraphError as e:
            raise ValueError(f"rules: follow-up: {e}") from None
        graph = self.last_graph[1]
        plan = replan_with_follow_up(graph, self.plans[region.id], other, rules, region.id)
        self.plans[region.id] = plan
        return RulesOutcome(plan.decision, self.windowed_cuts(graph, plan), note=plan.warnings[0] if plan.warnings else "")


def _removes_points(graph, cut) -> np.ndarray | None:
    """The plant model's surface of what ``cut`` removes (None when its organ is not in the graph)."""
    if cut.organ is None or cut.organ not in graph.organs:
        return None
    return removed_surface_points(graph, cut.organ, cut.point, step_m=0.002)


def _keeps_points(graph, cut) -> np.ndarray | None:
    """The plant model's surface of the wood ``cut`` leaves standing within ``KEEPS_RADIUS_M`` of it (None when its
    organ is not in the graph)."""
    if cut.organ is None or cut.organ not in graph.organs:
        return None
    return kept_surface_points(graph, cut.organ, cut.point, KEEPS_RADIUS_M, step_m=0.002)


def cut_window(cut, margin_m: float) -> tuple[float, float]:
    """The signed offsets along the organ (m) a cut may move by and stay ``margin_m`` inside the two points the
    rules placed it between (eq. 4.5's p1 and p2: a node, the base), plus the point itself (a cut at the d-point
    of eq. 4.5 lies on p2: it may only move down); (0, 0) when the window is narrower than twice the margin."""
    lo = cut.between[0] + margin_m - cut.s
    hi = cut.between[1] - margin_m - cut.s
    return (round(min(0.0, lo), 4), round(max(0.0, hi), 4)) if lo <= hi else (0.0, 0.0)
