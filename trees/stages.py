"""Perception stages the mission calls through its services (wired to the perception package)."""

from __future__ import annotations

from behaviours.record import MissionCut
from perception.plant_types import CutPlan, PlantGraphError
from perception.rules import RegionNotFoundError, plan_region


class RulesStage:
    """The plant model and the agronomic rules on a region's fused cloud:
    ``(fusion, region, regions) -> (decision, [MissionCut])``. Keeps each region's ``CutPlan`` in
    ``plans`` (by region id) for the report and the evaluation. A cloud the rules cannot read (no cordon,
    the region not found in it) raises ValueError, which the tree records as ``no_valid_cut``."""

    def __init__(self, config, intrinsics=None, plant: int = 1) -> None:
        self.config = config
        self.intrinsics = intrinsics
        self.plant = plant
        self.plans: dict[int, CutPlan] = {}

    def __call__(self, fusion, region, regions):
        neighbours = [r.origin for r in regions if r.id != region.id]
        try:
            plan = plan_region(fusion, region.target, self.config.rules, plant=self.plant, number=region.id,
                               neighbour_origins=neighbours, intrinsics=self.intrinsics)
        except (PlantGraphError, RegionNotFoundError) as e:
            raise ValueError(f"rules: {e}") from None
        self.plans[region.id] = plan
        cuts = [MissionCut(c.designation, c.kind, c.organ_class, c.point, c.axis,
                           extras={"role": c.role, "organ": c.organ, "direction": [round(float(v), 4) for v in c.direction]})
                for c in plan.cuts]
        return plan.decision, cuts
