"""What the mission records as it goes, region by region and cut by cut (written into the report)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from core.cut import Cut
from perception.types import RGBDFrame

PROCESSED = ("done", "no_cut", "duplicate")  # region statuses that leave nothing undone


def _counts(counts: Counter) -> str:
    return ", ".join(f"{n} {k}" for k, n in counts.most_common())


@dataclass
class CutRecord:
    """The mission's record of one cut: the cut itself (``core.cut.Cut``, as the rules stage made it; its window,
    and once planned ``closes_at``, where the plan puts the blades) and what became of it: ``status`` planned /
    executed / missed / deferred; ``planner`` that reached it; ``reason`` why it was missed; ``recoveries`` tried
    on it; ``slid_m`` how far its plan slid it inside its window; ``deferred`` whether it was put after the
    region's later cuts once (``DeferCut``)."""

    cut: Cut
    status: str = "planned"  # planned / executed / missed / deferred
    planner: str = ""
    reason: str = ""
    recoveries: list[str] = field(default_factory=list)
    slid_m: float = 0.0
    deferred: bool = False

    @property
    def designation(self) -> str:
        return self.cut.designation

    def to_json(self) -> dict:
        c = self.cut
        out: dict[str, object] = {"designation": c.designation, "kind": c.kind, "organ_class": c.organ_class,
               "point_m": [round(float(v), 4) for v in c.point], "axis": [round(float(v), 4) for v in c.axis],
               "slide_m": [float(v) for v in c.window],
               "closes_at_m": None if c.closes_at is None else [round(float(v), 4) for v in c.closes_at],
               "status": self.status, "planner": self.planner, "reason": self.reason, "recoveries": self.recoveries,
               "role": c.role, "organ": c.organ,
               "direction": None if c.direction is None else [round(float(v), 4) for v in c.direction]}
        if self.slid_m:
            out["slid_m"] = round(self.slid_m, 4)
        if self.deferred:
            out["deferred"] = True
        return out


@dataclass
class RegionRecord:
    id: int
    class_name: str
    origin: np.ndarray
    status: str = "pending"  # pending / done / missed / skipped / unreachable / no_cut / duplicate
    decision: str = ""
    reason: str = ""
    last_failure: str = ""  # "code: message" of the last step that failed in this region (why it was skipped)
    cuts: list[CutRecord] = field(default_factory=list)
    recoveries: list[str] = field(default_factory=list)
    fusion: dict = field(default_factory=dict)
    attempts: int = 0
    found: bool = False  # added from a scan's plant graph (the detection missed it)
    follow_up: str = ""  # what a follow-up scan changed ("" when none was made)
    second_look: str = ""  # what a second look changed ("" when none was made)

    def unfinished(self) -> str | None:
        """Why this record shows the region's pruning unfinished, in the operator's words; None when every cut was
        executed and the region was not left before its end. The first cut not executed (its reason: no pose in the
        window, planning failed with the planner's reason, a jam, skipped after N attempts), else the region's status
        when it was left (pending, skipped, unreachable) with its reason. The score adds what the referee saw
        (``mission.evaluation.incomplete_cause``); the region's picture shows this."""
        for c in self.cuts:
            if c.status != "executed":
                return f"{c.designation} {c.status}: {c.reason or self.last_failure or self.reason or 'not attempted'}"
        if self.status in ("pending", "skipped", "unreachable"):
            return f"region {self.status}{': ' + self.reason if self.reason else ''}"
        return None

    def to_json(self) -> dict:
        return {"id": self.id, "class": self.class_name, "origin_m": [round(float(v), 4) for v in self.origin],
                "found_in_scan": self.found, "status": self.status, "decision": self.decision, "reason": self.reason,
                "cuts_planned": len(self.cuts), "cuts_executed": sum(c.status == "executed" for c in self.cuts),
                "cuts_missed": sum(c.status == "missed" for c in self.cuts), "recoveries": self.recoveries,
                "cuts": [c.to_json() for c in self.cuts], "fusion": self.fusion, "follow_up": self.follow_up,
                "second_look": self.second_look}


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class RegionEnd:
    """A region's work has ended: done, skipped, no cut, duplicate, unreachable, or the mission ended first
    (``MissionServices.region_ends`` is notified with it; the report draws the region's picture from it).

    ``region``: its record; ``target``: the centre of its scan pattern (base_link; None when it was never scanned);
    ``frames``: its scan frames (RGBDFrame, empty when it was never scanned); ``note``: why it ended otherwise than by
    its own steps ("" when it did)."""

    region: RegionRecord
    target: np.ndarray | None = None
    frames: tuple[RGBDFrame, ...] = ()
    note: str = ""


@dataclass
class MissionRecord:
    regions: list[RegionRecord] = field(default_factory=list)
    recoveries: Counter = field(default_factory=Counter)
    outcome: str = "running"  # running, then one of mission.outcome.OUTCOMES
    reason: str = ""
    detections: int = 0
    last_failure: str = ""  # "step: code: message" of the last step that failed (what an abort reports)

    def region(self, region_id: int) -> RegionRecord:
        for r in self.regions:
            if r.id == region_id:
                return r
        raise KeyError(region_id)

    def shortfall(self) -> str | None:
        """Why this record is not a whole vine pruned, in one line, or None when every region was processed (done, no
        cut, duplicate) and every planned cut made: no region found, or how many regions (by status) and cuts (by the
        error that ended them) were missed, e.g. ``1 of 6 regions missed (1 skipped); 2 of 9 cuts missed (1 plan_failed,
        1 shears_jammed)``."""
        if not self.regions:
            return "no pruning region was found"
        regions = Counter(r.status for r in self.regions if r.status not in PROCESSED)
        cuts = [c for r in self.regions for c in r.cuts]
        causes = Counter((c.reason or "not attempted").split(":")[0] for c in cuts if c.status != "executed")
        parts = []
        if regions:
            parts.append(f"{sum(regions.values())} of {len(self.regions)} regions missed ({_counts(regions)})")
        if causes:
            parts.append(f"{sum(causes.values())} of {len(cuts)} cuts missed ({_counts(causes)})")
        return "; ".join(parts) or None

    def note_recovery(self, region: RegionRecord | None, cut: CutRecord | None, name: str) -> None:
        self.recoveries[name] += 1
        if region is not None:
            region.recoveries.append(name)
        if cut is not None:
            cut.recoveries.append(name)
