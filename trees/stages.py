"""Perception stages the mission calls through its services (wired to the perception package)."""

from __future__ import annotations

from behaviours.record import MissionCut
from perception.plant_types import CutPlan, PlantGraphError
from perception.rules import RegionNotFoundError, plan_region


class RulesStage:
    """The plant model and the agronomic rules on a region's fused cloud:
    ``(fusion, region, regions, views=None) -> (decision, [MissionCut])``; ``views``: the scan's (frames,
    instances per frame), with which the vigour is measured on the masks. Keeps each region's ``CutPlan`` in
    ``plans`` (by region id) for the report and the evaluation. A cloud the rules cannot read (no cordon,
    the region not found in it) raises ValueError, which the tree records as ``no_valid_cut``."""

    def __init__(self, config, intrinsics=None, plant: int = 1) -> None:
        self.config = config
        self.intrinsics = intrinsics
        self.plant = plant
        self.plans: dict[int, CutPlan] = {}

    def __call__(self, fusion, region, regions, views=None):
        neighbours = [r.origin for r in regions if r.id != region.id]
        frames, instances = views if views is not None else (None, None)
        try:
            plan = plan_region(fusion, region.target, self.config.rules, plant=self.plant, number=region.id,
                               neighbour_origins=neighbours, intrinsics=self.intrinsics, frames=frames,
                               instances_per_frame=instances,
                               target_tolerance_m=self.config.mission.region_match_m)
        except (PlantGraphError, RegionNotFoundError) as e:
            raise ValueError(f"rules: {e}") from None
        self.plans[region.id] = plan
        margin = self.config.mission.cut_window_margin_m
        cuts = [MissionCut(c.designation, c.kind, c.organ_class, c.point, c.axis,
                           extras={"role": c.role, "organ": c.organ, "direction": [round(float(v), 4) for v in c.direction]},
                           slide=cut_window(c, margin))
                for c in plan.cuts]
        return plan.decision, cuts


def cut_window(cut, margin_m: float) -> tuple[float, float]:
    """The signed offsets along the organ (m) a cut may move by and stay ``margin_m`` inside the two points the
    rules placed it between (eq. 4.5's p1 and p2: a node, the base), plus the point itself (a cut at the d-point
    of eq. 4.5 lies on p2: it may only move down); (0, 0) when the window is narrower than twice the margin."""
    lo = cut.between[0] + margin_m - cut.s
    hi = cut.between[1] - margin_m - cut.s
    return (round(min(0.0, lo), 4), round(max(0.0, hi), 4)) if lo <= hi else (0.0, 0.0)
