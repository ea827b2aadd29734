"""Faults injected into the mission's own services on the fake (``sim_hw.faults``): the planner that finds nothing
(``plan_fail``) and the segmenter that misses a frame's organs or sees one that is not there (``missed_detection``,
``false_detection``). The hardware's faults live in the fakes themselves."""

from __future__ import annotations

from typing import Any

import numpy as np

from hardware.interfaces import Clock
from perception.types import Instance, RGBDFrame
from planning.types import FailureReason, PlanResult
from sim_hw.faults import FaultPlan


class FaultyPlanner:
    """A ``MotionPlanner`` whose every ``plan_*`` call is a ``plan_fail`` opportunity (``cut=K``: the first plan toward
    cut K): when the fault fires the call returns a failed plan (``ik``, "injected planning failure") without planning.
    Everything else passes through."""

    def __init__(self, planner: Any, faults: FaultPlan, clock: Clock) -> None:
        self._planner = planner
        self._faults = faults
        self._clock = clock

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._planner, name)
        if not (name.startswith("plan_") and callable(attr)):
            return attr

        def plan(*args: Any, **kwargs: Any) -> Any:
            toward_cut = name.startswith("plan_to_cut")
            if self._faults.opportunity("plan_fail", self._clock.now(), toward_cut=toward_cut) is not None:
                return PlanResult(reason=FailureReason.IK, message=f"{name}: injected planning failure")
            return attr(*args, **kwargs)

        return plan


class FaultySegmenter:
    """A segmenter whose every frame is a ``missed_detection`` and a ``false_detection`` opportunity: a missed frame
    has no instance; a false one gets a spur-shaped blob (a 10 x 60 px bar, confidence 0.9) at a random place."""

    def __init__(self, segmenter: Any, faults: FaultPlan, clock: Clock) -> None:
        self._segmenter = segmenter
        self._faults = faults
        self._clock = clock

    def segment(self, frame: RGBDFrame) -> list[Instance]:
        found = self._segmenter.segment(frame)
        now = self._clock.now()
        if self._faults.opportunity("missed_detection", now) is not None:
            found = []
        if self._faults.opportunity("false_detection", now) is not None:
            h, w = frame.depth_m.shape
            rng = self._faults.rng
            r, c = int(rng.integers(0, max(1, h - 60))), int(rng.integers(0, max(1, w - 10)))
            mask = np.zeros((h, w), bool)
            mask[r:r + 60, c:c + 10] = True
            found = [*found, Instance("spur", mask, 0.9, int(rng.integers(2_000_000, 3_000_000)))]
        return found

    def __getattr__(self, name: str) -> Any:
        return getattr(self._segmenter, name)
