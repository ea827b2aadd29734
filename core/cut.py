"""The one cut type, from the rules that choose a cut to the shears that make it.

The rules (``perception.rules``) place a ``Cut`` on an organ of the plant model; the mission's rules stage gives it
the ``window`` it may slide in and the wood it ``removes`` and ``keeps``; the mission records it
(``behaviours.record.CutRecord``); the planner (``planning.tasks.MotionPlanner.plan_to_cut``) plans to a point of
its window, and the leaf that asked (``PlanCut``) sets ``closes_at``, where that plan puts the blades. Nothing
converts it on the way: every stage reads the fields it needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Cut:
    """One pruning cut.

    Where: ``point``, where the blades close (on the organ's axis; base_link, m, once the rules ran on a fused
    cloud); ``axis``, the organ's direction there (from its origin to its end; any length but zero);
    ``window``, the signed offsets along ``axis`` (m) the cut may move by and keep its buds (low <= 0 <= high;
    (0, 0): the point only); ``closes_at``, None until planned, then where the plan puts the blade centre (the
    point, or the point slid inside the window).

    What (set by the rules; a cut made from a point and an axis alone leaves them at their defaults):
    ``designation`` ``Plant.Region.Order``; ``kind`` the region's decision; ``role`` ``kept_cane`` (shortens the
    kept cane to its count nodes), ``base_bud`` (keeps the base buds only), ``parent`` (the second cut, on the
    parent above the kept cane) or ``clean`` (removes the region at the cordon); ``organ`` / ``organ_class`` the
    organ cut (-1 / "" when unknown); ``direction`` the unit cut direction across the organ (eq. 4.6 in 3D:
    perpendicular to the axis, facing the camera); ``s`` the arc length of the point along the organ;
    ``between`` the arc lengths of the two points it lies between (eq. 4.5's p1 and p2); ``order`` its place in
    the region's plan; ``moved_m`` how far eq. 4.5's straight-line point was moved to lie on the organ;
    ``removes`` / ``keeps`` the plant model's surface of what the cut removes (it leaves the planning scene once
    cut) / of the wood it leaves standing near it (N x 3, or None).

    Raises ValueError, naming the cut and the field, for a point or axis that is not 3 finite numbers, a zero
    axis or a window that does not hold the point.
    """

    point: np.ndarray
    axis: np.ndarray
    designation: str = ""
    window: tuple[float, float] = (0.0, 0.0)
    kind: str = ""
    role: str = ""
    organ: int = -1
    organ_class: str = ""
    direction: np.ndarray | None = None
    s: float = 0.0
    between: tuple[float, float] = (0.0, 0.0)
    order: int = 0
    moved_m: float = 0.0
    removes: np.ndarray | None = field(default=None, repr=False)
    keeps: np.ndarray | None = field(default=None, repr=False)
    closes_at: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.point = np.asarray(self.point, float)
        self.axis = np.asarray(self.axis, float)
        for n, v in (("point", self.point), ("axis", self.axis)):
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"cut {self.designation} {n}: expected 3 finite numbers, got {v!r}")
        if np.linalg.norm(self.axis) < 1e-9:
            raise ValueError(f"cut {self.designation} axis: must not be zero")
        lo, hi = (float(v) for v in self.window)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= 0.0 <= hi):
            raise ValueError(f"cut {self.designation} window: expected (low <= 0, high >= 0) in m, got {self.window!r}")
        self.window = (lo, hi)

    def unit_axis(self) -> np.ndarray:
        """``axis`` scaled to length 1."""
        return self.axis / np.linalg.norm(self.axis)

    def points(self, offsets: tuple[float, ...] | list[float] = ()) -> list[tuple[float, np.ndarray]]:
        """(offset, point) to try: the pruning point, then each of ``offsets`` inside the window, in that order."""
        a = self.unit_axis()
        out = [(0.0, self.point)]
        out += [(float(d), self.point + float(d) * a) for d in offsets if d != 0.0 and self.window[0] <= d <= self.window[1]]
        return out

    def to_json(self) -> dict:
        """The rules' view of the cut (the plan's JSON)."""
        return {"designation": self.designation, "kind": self.kind, "role": self.role, "organ": self.organ,
                "organ_class": self.organ_class, "point_m": [round(float(v), 5) for v in self.point],
                "axis": [round(float(v), 4) for v in self.axis],
                "direction": None if self.direction is None else [round(float(v), 4) for v in self.direction],
                "s_m": round(self.s, 4), "between_m": [round(float(v), 4) for v in self.between],
                "moved_mm": round(1000.0 * self.moved_m, 2)}
