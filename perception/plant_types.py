"""Types of the plant model and of the pruning decision: ``Organ``, ``PlantGraph``, ``PruningRegion``, ``CutPlan``
(its cuts are ``core.cut.Cut``, the one cut type every stage shares).

Frames: every position is in ``base_link`` (m) when the graph comes from a fused cloud; a graph built by hand may
use any right-handed frame with ``up`` as its vertical. Organ axes run from the organ's origin, *on its parent's
axis* (where it grows from, as in the simulated vine), to its end; arc lengths ``s`` are measured from there.
Parentage follows thesis Table 4.2: cordon -> arm / spur / cane, arm -> spur / cane, spur -> cane, cane -> node.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from core.cut import Cut
from perception import polyline as pl
from perception.types import ORGAN_CLASSES

# Thesis Table 4.2: the classes each class may grow from.
ALLOWED_PARENTS: dict[str, tuple[str, ...]] = {
    "cordon": (),
    "arm": ("cordon",),
    "spur": ("cordon", "arm"),
    "cane": ("cordon", "arm", "spur"),
    "node": ("cane",),
}
REGION_ROOT_CLASSES: tuple[str, ...] = ("arm", "spur", "cane")
DECISIONS: tuple[str, ...] = ("clean_cut", "base_bud_cut", "spur_cut", "replacement_cut", "no_cut")
LOCATIONS: tuple[str, ...] = ("dorsal", "intermediate", "ventral")


class PlantGraphError(ValueError):
    """The plant graph is malformed (no cordon, a node without its cane, a cycle ...); the message says where."""


@dataclass
class Organ:
    """One organ of the plant model.

    ``axis``: (M, 3) polyline from the origin to the end (m); ``diameters``: (M,) diameter at each vertex (m, NaN
    where unknown). ``parent_s``: arc length along the parent's axis where the organ grows from (m; for a node, its
    centre's position along its cane). ``base_s``: arc length along this organ's own axis where it leaves its
    parent's surface (m; 0 for a cordon or a node); ``emerge_s``: where along the parent that is, the point
    projected on the parent's axis (m; None: ``parent_s``). A cane can start inside its spur's wood and run in it
    for centimetres; what an agronomist (and a camera) sees is where it emerges. ``points``: the cloud points of
    the organ (N, 3), kept for the measurements (may be empty for a hand-built organ). ``instances``: the fused
    instance ids it was made from. ``base_point``: where the junction model's cylinder axis of the organ leaves its
    parent's wood (m; None where the model did not fit, or for an organ of known geometry).
    """

    id: int
    class_name: str
    axis: np.ndarray
    # None (the default): unknown, NaN at every vertex; always an (M,) array after __post_init__
    diameters: np.ndarray = cast(np.ndarray, None)
    parent: int | None = None
    parent_s: float = 0.0
    base_s: float = 0.0
    emerge_s: float | None = None
    base_point: np.ndarray | None = None
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    point_views: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    instances: tuple[int, ...] = ()
    score: float = 1.0
    views: int = 0

    def __post_init__(self) -> None:
        self.axis = np.asarray(self.axis, float).reshape(-1, 3)
        if self.diameters is None:
            self.diameters = np.full(len(self.axis), np.nan)
        self.diameters = np.asarray(self.diameters, float).reshape(-1)
        self.points = np.asarray(self.points, float).reshape(-1, 3)
        self.point_views = np.asarray(self.point_views, np.int32).reshape(-1)

    # ----------------------------------------------------------------- geometry
    @property
    def along(self) -> float:
        """Where along its parent the organ emerges (m): ``emerge_s``, or ``parent_s`` when unknown."""
        return self.parent_s if self.emerge_s is None else self.emerge_s

    @property
    def origin(self) -> np.ndarray:
        return self.axis[0]

    @property
    def end(self) -> np.ndarray:
        return self.axis[-1]

    @property
    def length(self) -> float:
        return pl.length(self.axis)

    @property
    def centre(self) -> np.ndarray:
        """The middle of the axis (for a node: its position)."""
        return pl.point_at(self.axis, self.length / 2.0)

    def point_at(self, s: float) -> np.ndarray:
        return pl.point_at(self.axis, s)

    def tangent_at(self, s: float, span: float = 0.005) -> np.ndarray:
        return pl.tangent_at(self.axis, s, span)

    def diameter_at(self, s: float) -> float:
        """Diameter at arc length ``s`` (m), NaN when the profile is unknown."""
        return pl.value_at(self.axis, self.diameters, s)

    @property
    def radius(self) -> float:
        """Median radius over the profile (m); 0 when unknown."""
        d = self.diameters[np.isfinite(self.diameters)]
        return float(np.median(d)) / 2.0 if d.size else 0.0

    def closest(self, p: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(arc length, distance to the axis, closest axis point) of ``p``."""
        return pl.closest_one(self.axis, p)

    def to_json(self) -> dict:
        return {"id": self.id, "class": self.class_name, "parent": self.parent, "parent_s_m": round(self.parent_s, 4),
                "origin_m": [round(float(v), 4) for v in self.origin], "end_m": [round(float(v), 4) for v in self.end],
                "length_m": round(self.length, 4), "radius_mm": round(1000.0 * self.radius, 2),
                "instances": list(self.instances), "views": self.views}


@dataclass
class PlantGraph:
    """Organs by id with their parentage (thesis Table 4.2); ``validate`` raises ``PlantGraphError`` when malformed.

    ``up``: the unit vertical of the graph's frame; ``row``: the horizontal unit direction of the row (along the
    cordon), used for the lateral / cross split of verticality (eq. 4.2). ``unattached`` lists the fused instances
    the builder could not place, with the reason; ``warnings`` what it repaired. ``view``: the mean line of sight
    of the cameras (unit); ``cameras``: view index -> registered ``T_base_camera`` of the views the organs' points
    came from (``Organ.point_views``), and ``focal_px`` the cameras' focal length (px): both let the vigour be
    measured on the points' rays (``measurements.vigour_silhouette``); empty / None for a hand-built graph.
    """

    organs: dict[int, Organ]
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    row: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    view: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    cameras: dict[int, np.ndarray] = field(default_factory=dict)
    focal_px: float | None = None
    unattached: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.up = pl.unit(self.up)
        self.row = pl.unit(self.row - self.up * float(np.dot(self.row, self.up)))
        self.view = pl.unit(self.view)

    # ----------------------------------------------------------------- structure
    def children(self, organ_id: int) -> list[Organ]:
        """The organs growing from ``organ_id``, in order along it (by where they emerge, ``Organ.along``)."""
        return sorted((o for o in self.organs.values() if o.parent == organ_id), key=lambda o: (o.along, o.id))

    def nodes_of(self, cane_id: int) -> list[Organ]:
        """The nodes of a cane sorted along it from its origin."""
        return [c for c in self.children(cane_id) if c.class_name == "node"]

    def descendants(self, organ_id: int) -> list[int]:
        """Depth-first (pre-order) ids of the sub-tree below ``organ_id``, children in order along their parent."""
        out: list[int] = []
        stack = [c.id for c in reversed(self.children(organ_id))]
        seen = {organ_id}
        while stack:
            i = stack.pop()
            if i in seen:
                raise PlantGraphError(f"organ {i}: reached twice from organ {organ_id} (parentage forms a cycle)")
            seen.add(i)
            out.append(i)
            stack.extend(c.id for c in reversed(self.children(i)))
        return out

    def of_class(self, name: str) -> list[Organ]:
        return sorted((o for o in self.organs.values() if o.class_name == name), key=lambda o: o.id)

    def chain(self, organ_id: int) -> list[int]:
        """``organ_id`` and its ancestors up to the root of its tree (normally a cordon)."""
        out = [organ_id]
        o = self.organs[organ_id]
        while o.parent is not None:
            if o.parent in out:
                raise PlantGraphError(f"organ {organ_id}.parent: parentage forms a cycle through organ {o.parent}")
            out.append(o.parent)
            o = self.organs[o.parent]
        return out

    def cordon_of(self, organ_id: int) -> int | None:
        top = self.organs[self.chain(organ_id)[-1]]
        return top.id if top.class_name == "cordon" else None

    def region_root_of(self, organ_id: int) -> int | None:
        """The organ of the chain that grows from the cordon (the pruning region's root), None for a cordon."""
        ch = self.chain(organ_id)
        for a, b in zip(ch, ch[1:], strict=False):
            if self.organs[b].class_name == "cordon":
                return a
        return None

    def plant_distance(self, organ_id: int) -> float:
        """Distance from the cordon to where this organ emerges, measured along the plant, not as height (m).

        The sum of ``Organ.along`` of the organ and of each ancestor up to (not including) the region root: a
        cane emerging 3 cm up a spur that stands on the cordon is 0.03 m from the cordon whatever the spur's angle.
        """
        d = 0.0
        o = self.organs[organ_id]
        while o.parent is not None and self.organs[o.parent].class_name != "cordon":
            d += o.along
            o = self.organs[o.parent]
        return d

    def region_roots(self) -> list[Organ]:
        """Organs of class arm / spur / cane growing from a cordon, ordered along their cordon."""
        roots = [o for o in self.organs.values()
                 if o.class_name in REGION_ROOT_CLASSES and o.parent is not None
                 and self.organs[o.parent].class_name == "cordon"]
        return sorted(roots, key=lambda o: (o.parent, o.parent_s, o.id))

    # ----------------------------------------------------------------- validation
    def validate(self) -> None:
        """Raise ``PlantGraphError`` naming the organ for: no cordon, an unknown class, bad geometry, a missing
        parent, a cycle, or a parent Table 4.2 does not allow (a node must grow on a cane)."""
        if not self.organs:
            raise PlantGraphError("plant graph: has no organs (no cordon)")
        if not any(o.class_name == "cordon" for o in self.organs.values()):
            raise PlantGraphError("plant graph: has no cordon; every organ must grow, through its parents, from one")
        for oid, o in self.organs.items():
            self._check_organ(oid, o)
        for oid in self.organs:
            self.chain(oid)  # raises on cycles
        for oid, o in self.organs.items():
            self._check_parent(oid, o)

    def _check_organ(self, oid: int, o: Organ) -> None:
        """Raise PlantGraphError for an organ under another id, of an unknown class, bad geometry or a missing parent."""
        where = f"organ {oid} ({o.class_name})"
        if o.id != oid:
            raise PlantGraphError(f"{where}: stored under id {oid} but its id is {o.id}")
        if o.class_name not in ORGAN_CLASSES:
            raise PlantGraphError(f"{where}.class_name: {o.class_name!r} is not one of {', '.join(ORGAN_CLASSES)}")
        if len(o.axis) < 1 or not np.all(np.isfinite(o.axis)):
            raise PlantGraphError(f"{where}.axis: expected at least one finite [x, y, z] vertex (m)")
        if o.class_name != "node" and (len(o.axis) < 2 or o.length <= 1e-6):
            raise PlantGraphError(f"{where}.axis: a {o.class_name} needs a polyline of non-zero length")
        if len(o.diameters) != len(o.axis):
            raise PlantGraphError(f"{where}.diameters: {len(o.diameters)} values for {len(o.axis)} axis vertices")
        if o.parent is not None and o.parent not in self.organs:
            raise PlantGraphError(f"{where}.parent: organ {o.parent} does not exist")

    def _check_parent(self, oid: int, o: Organ) -> None:
        """Raise PlantGraphError for an organ lacking the parent its class needs, a parent Table 4.2 forbids or a bad parent_s."""
        where = f"organ {oid} ({o.class_name})"
        allowed = ALLOWED_PARENTS[o.class_name]
        if o.parent is None:
            if allowed:
                raise PlantGraphError(f"{where}.parent: a {o.class_name} must grow from a {' or '.join(allowed)}, "
                                      "it has no parent")
            return
        pk = self.organs[o.parent].class_name
        if pk not in allowed:
            raise PlantGraphError(f"{where}.parent: a {o.class_name} cannot grow from a {pk} "
                                  f"(Table 4.2 allows: {', '.join(allowed) or 'none'})")
        if not np.isfinite(o.parent_s) or o.parent_s < 0:
            raise PlantGraphError(f"{where}.parent_s: expected a non-negative arc length (m), got {o.parent_s}")

    def to_json(self) -> dict:
        return {"organs": [o.to_json() for o in sorted(self.organs.values(), key=lambda o: o.id)],
                "unattached": self.unattached, "warnings": self.warnings}


@dataclass
class PruningRegion:
    """The assessments of one pruning region (thesis 4.2.2): the sub-tree of an arm, spur or cane on the cordon.

    ``origin``: where the root grows from the cordon axis; ``cordon_s``: its arc length along the cordon.
    ``canes``: the canes of the region in depth-first order (eq. count); ``basal_cane``: the cane closest to the
    cordon along the plant; ``basal_parent``: its parent's class; ``new``: the basal cane grows on the cordon;
    ``replacement``: it grows on an arm. ``vertical`` and ``verticality``: eq. 4.2 (lateral, cross ratios);
    ``vigour_mm``: basal cane diameter by the configured estimator, ``vigour_mm_baseline`` by the thesis' 20
    segments; ``spacing_m``: eq. 4.4 distance to the adjacent regions (None without a neighbour);
    ``vigour_point``: the basal cane's axis point in the middle of the vigour window (where it was measured);
    ``basal_axis``: the basal cane's axis polyline from where it emerges (base_link, m); ``vigour_read_m``: the
    stretch (m above where the basal cane emerges) its vigour was read on when no view saw its window or the stretch
    above it (None when they did).
    """

    index: int
    root: int
    root_class: str
    cordon: int
    origin: np.ndarray
    cordon_s: float
    location: str
    canes: list[int]
    basal_cane: int | None
    basal_parent: str | None
    new: bool
    replacement: bool
    growth: str | None
    vertical: bool | None
    verticality: tuple[float, float] | None
    vigour_mm: float | None
    vigour_mm_baseline: float | None
    spacing_m: float | None
    vigour_in_band: bool | None = None
    too_close: bool = False
    vigour_point: np.ndarray | None = None
    vigour_estimator: str | None = None
    basal_axis: np.ndarray | None = None
    vigour_read_m: tuple[float, float] | None = None

    def to_json(self) -> dict:
        def r(v: float | None, n: int = 4) -> float | None:
            return None if v is None else round(float(v), n)

        return {"index": self.index, "root": self.root, "root_class": self.root_class, "cordon": self.cordon,
                "origin_m": [round(float(v), 4) for v in self.origin], "cordon_s_m": r(self.cordon_s),
                "location": self.location, "canes": self.canes, "basal_cane": self.basal_cane,
                "basal_parent": self.basal_parent, "new": self.new, "replacement": self.replacement,
                "growth": self.growth, "vertical": self.vertical,
                "verticality_ratios": None if self.verticality is None else [r(v) for v in self.verticality],
                "vigour_mm": r(self.vigour_mm, 2), "vigour_mm_baseline": r(self.vigour_mm_baseline, 2),
                "vigour_estimator": self.vigour_estimator,
                "vigour_read_m": None if self.vigour_read_m is None else [r(v) for v in self.vigour_read_m],
                "vigour_in_band": self.vigour_in_band, "spacing_m": r(self.spacing_m), "too_close": self.too_close,
                "vigour_point_m": None if self.vigour_point is None else [round(float(v), 4) for v in self.vigour_point]}


@dataclass
class CutPlan:
    """The decision for one region and its cuts in execution order (the kept-cane cut first).

    ``rule``: the index of the decision-table row that fired and ``reason`` its description; ``warnings``:
    what placement had to improvise (a missing node, a skipped second cut); ``follow_up``: a point (the graph's
    frame, m) a further scan should look at because placement missed a node there (the kept cane's node N + 1,
    or a base-bud cut's first node, where the cane's seen end is close above the last node seen: the cane may
    run on out of the scan's views), or None; ``second_look``: the second cut was dropped because the parent's
    surface came closer than ``kept_clearance_m`` to the kept cane everywhere it may go, or because its span, long
    enough counted to the next organ, is short counted to the parent's seen end (the parent's top unresolved), and
    the region should be scanned again with a wider pattern (``placement.second_look_scale``) and planned from both scans.
    """

    plant: int
    region: PruningRegion
    decision: str
    rule: int
    reason: str
    cuts: list[Cut]
    warnings: list[str] = field(default_factory=list)
    follow_up: np.ndarray | None = None
    second_look: bool = False

    def to_json(self) -> dict:
        return {"plant": self.plant, "region": self.region.to_json(), "decision": self.decision, "rule": self.rule,
                "reason": self.reason, "cuts": [c.to_json() for c in self.cuts], "warnings": self.warnings,
                "follow_up_m": None if self.follow_up is None else [round(float(v), 5) for v in self.follow_up],
                "second_look": self.second_look}
