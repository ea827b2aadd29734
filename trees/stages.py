"""Perception stages the mission calls through its services (wired to the perception package)."""

from __future__ import annotations


class RulesStage:
    """The plant model and the agronomic rules on a region's fused cloud: ``(fusion, region, regions) ->
    (decision, [MissionCut])``."""

    def __init__(self, config, plant: str = "1") -> None:
        self.config = config
        self.plant = plant

    def __call__(self, fusion, region, regions):
        raise ValueError("the rules stage is not wired yet")
