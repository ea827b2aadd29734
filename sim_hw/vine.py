"""The simulated vine: organs with geometry and parentage, trellis structures, and ground truth.

World frame (``world``): x along the row, y away from the robot side of the row, z up, ground at z = 0.
Every organ is a polyline (m) with a radius per vertex (m); a node is a short swelling on its cane,
placed by arc length along it. Parentage follows thesis Table 4.2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from perception.types import ORGAN_CLASSES
from sim_hw.geometry import arc_lengths, closest_on_polyline, point_at, tangent_at, truncate, value_at
from sim_hw.plausibility import organ_problem

# Thesis Table 4.2: which organ classes may be the parent of each class.
ALLOWED_PARENTS: dict[str, tuple[str, ...]] = {
    "cordon": (),
    "arm": ("cordon",),
    "spur": ("cordon", "arm"),
    "cane": ("cordon", "arm", "spur"),
    "node": ("cane",),
}
REGION_ROOT_CLASSES = ("arm", "spur", "cane")


class VineError(ValueError):
    """A vine description is invalid; the message names the organ and the field."""


@dataclass
class Organ:
    id: int
    kind: str
    points: np.ndarray  # (N, 3) m, from origin (at the parent) to end
    radii: np.ndarray  # (N,) m
    parent: int | None = None
    parent_s: float = 0.0  # arc length along the parent where this organ starts (m)

    @property
    def length(self) -> float:
        return float(arc_lengths(self.points)[-1])

    @property
    def origin(self) -> np.ndarray:
        return self.points[0]

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]

    def mean_diameter(self, s0: float, s1: float, n: int = 9) -> float:
        s1 = min(s1, self.length)
        s0 = min(s0, s1)
        ss = np.linspace(s0, s1, n)
        return float(2.0 * np.mean([value_at(self.points, self.radii, s) for s in ss]))

    def copy(self) -> Organ:
        return Organ(self.id, self.kind, self.points.copy(), self.radii.copy(), self.parent, self.parent_s)


@dataclass
class Structures:
    """Trellis wire (along x at y = 0), posts and the ground plane."""

    wire_height: float = 0.9
    wire_radius: float = 0.0015
    wire_x: tuple[float, float] = (-1.0, 1.0)
    post_x: tuple[float, ...] = (-1.0, 1.0)
    post_size: float = 0.08
    post_height: float = 1.5


@dataclass
class RegionTruth:
    """Ground truth of one pruning region (the sub-tree of an arm, spur or cane growing on the cordon)."""

    index: int
    root: int
    cordon: int
    origin: np.ndarray
    location: str  # dorsal / intermediate / ventral
    basal_cane: int | None
    canes: list[int]
    vigour_mm: float | None
    vertical: bool | None
    growth: str | None  # up / down
    ratios: tuple[float, float] | None  # (lateral, cross) of eq. 4.2

    def to_json(self) -> dict:
        return {
            "index": self.index,
            "root": self.root,
            "cordon": self.cordon,
            "origin_m": [round(float(v), 5) for v in self.origin],
            "location": self.location,
            "basal_cane": self.basal_cane,
            "canes": self.canes,
            "vigour_mm": None if self.vigour_mm is None else round(self.vigour_mm, 3),
            "vertical": self.vertical,
            "growth": self.growth,
            "verticality_ratios": None if self.ratios is None else [round(float(r), 4) for r in self.ratios],
        }


@dataclass(frozen=True)
class TruthParams:
    """Thresholds used to derive region truth from geometry (degrees; see config ``sim.truth``)."""

    alpha_dorsal_deg: float = 120.0
    alpha_ventral_deg: float = 120.0
    alpha_lateral_deg: float = 30.0
    alpha_cross_deg: float = 30.0
    vigour_from_m: float = 0.01
    vigour_to_m: float = 0.06


@dataclass
class CutRecord:
    organ: int
    kind: str
    s: float
    point: np.ndarray
    removed: list[int]


@dataclass
class Vine:
    name: str
    organs: dict[int, Organ]
    structures: Structures = field(default_factory=Structures)
    seed: int | None = None
    version: int = 0  # bumped on every change of geometry (the renderer caches on it)

    # ------------------------------------------------------------ structure queries
    def children(self, organ_id: int) -> list[Organ]:
        return sorted((o for o in self.organs.values() if o.parent == organ_id), key=lambda o: o.parent_s)

    def descendants(self, organ_id: int) -> list[int]:
        out: list[int] = []
        stack = [organ_id]
        while stack:
            for c in self.children(stack.pop()):
                out.append(c.id)
                stack.append(c.id)
        return out

    def of_kind(self, kind: str) -> list[Organ]:
        return [o for o in self.organs.values() if o.kind == kind]

    def nodes_of(self, cane_id: int) -> list[Organ]:
        return [c for c in self.children(cane_id) if c.kind == "node"]

    def plant_distance(self, organ_id: int) -> float:
        """Distance from the cordon to this organ's origin, measured along the plant (m)."""
        d = 0.0
        o = self.organs[organ_id]
        while o.parent is not None and self.organs[o.parent].kind != "cordon":
            d += o.parent_s
            o = self.organs[o.parent]
        return d

    def cordon_of(self, organ_id: int) -> int | None:
        o = self.organs[organ_id]
        while o.parent is not None:
            o = self.organs[o.parent]
        return o.id if o.kind == "cordon" else None

    def region_roots(self) -> list[Organ]:
        roots = [
            o
            for o in self.organs.values()
            if o.kind in REGION_ROOT_CLASSES and o.parent is not None and self.organs[o.parent].kind == "cordon"
        ]
        return sorted(roots, key=lambda o: (o.origin[0], o.id))

    # ------------------------------------------------------------ validation
    def validate(self) -> None:
        """Raise VineError naming the organ and field for any inconsistency or implausible size or place (the bounds
        of ``sim_hw.plausibility``: the message gives the value and the bound)."""
        if not any(o.kind == "cordon" for o in self.organs.values()):
            raise VineError(f"vine {self.name!r}: has no cordon")
        for oid, o in self.organs.items():
            where = f"organ {oid} ({o.kind})"
            if o.kind not in ORGAN_CLASSES:
                raise VineError(f"{where}.class: {o.kind!r} is not one of {', '.join(ORGAN_CLASSES)}")
            if o.points.ndim != 2 or o.points.shape[1] != 3 or len(o.points) < 2:
                raise VineError(f"{where}.points: expected at least 2 points of 3 coordinates (m)")
            if not np.all(np.isfinite(o.points)):
                raise VineError(f"{where}.points: contains non-finite coordinates")
            if o.radii.shape != (len(o.points),) or not np.all(np.isfinite(o.radii)) or np.any(o.radii <= 0):
                raise VineError(f"{where}.radius_mm: expected one positive radius per point or a single value")
            if o.length <= 1e-6:
                raise VineError(f"{where}.points: the polyline has zero length")
            allowed = ALLOWED_PARENTS[o.kind]
            if o.parent is None:
                if allowed:
                    raise VineError(f"{where}.parent: a {o.kind} needs a parent ({' or '.join(allowed)})")
                continue
            if o.parent not in self.organs:
                raise VineError(f"{where}.parent: organ {o.parent} does not exist")
            pk = self.organs[o.parent].kind
            if pk not in allowed:
                raise VineError(
                    f"{where}.parent: a {o.kind} cannot grow from a {pk} (allowed: {', '.join(allowed) or 'none'})"
                )
        for oid in self.organs:  # cycles
            seen = {oid}
            o = self.organs[oid]
            while o.parent is not None:
                if o.parent in seen:
                    raise VineError(f"organ {oid}.parent: parentage forms a cycle through organ {o.parent}")
                seen.add(o.parent)
                o = self.organs[o.parent]
        self._validate_plausible()

    def _validate_plausible(self) -> None:
        """VineError naming the organ, the field, the value and the bound of ``sim_hw.plausibility`` it breaks."""
        for oid, o in self.organs.items():
            parent = self.organs[o.parent] if o.parent is not None and o.kind != "node" else None
            problem = organ_problem(o.kind, o.points, o.radii, None if parent is None else parent.points,
                                    None if parent is None else parent.radii)
            if problem:
                raise VineError(f"organ {oid} ({o.kind}).{problem}")

    # ------------------------------------------------------------ truth
    def region_truth(self, params: TruthParams | None = None) -> list[RegionTruth]:
        p = params or TruthParams()
        out: list[RegionTruth] = []
        for idx, root in enumerate(self.region_roots()):
            cordon = self.organs[root.parent]  # type: ignore[index]
            location = self._location(root, cordon, p)
            sub = [root.id, *self.descendants(root.id)]
            canes = [i for i in sub if self.organs[i].kind == "cane"]
            canes.sort(key=lambda i: (self.plant_distance(i), i))
            basal = canes[0] if canes else None
            vigour = vertical = growth = ratios = None
            if basal is not None:
                c = self.organs[basal]
                vigour = 1000.0 * c.mean_diameter(p.vigour_from_m, p.vigour_to_m)
                d = c.end - c.origin
                dz = max(abs(d[2]), 1e-9)
                ratios = (abs(d[0]) / dz, abs(d[1]) / dz)
                vertical = bool(
                    ratios[0] <= np.tan(np.radians(p.alpha_lateral_deg))
                    and ratios[1] <= np.tan(np.radians(p.alpha_cross_deg))
                )
                growth = "up" if d[2] >= 0 else "down"
            out.append(
                RegionTruth(idx, root.id, cordon.id, root.origin.copy(), location, basal, canes, vigour, vertical,
                            growth, ratios)
            )
        return out

    @staticmethod
    def _location(root: Organ, cordon: Organ, p: TruthParams) -> str:
        """Thesis eq. 4.1 in 3D: where around the cordon the region emerges (angle from the top)."""
        axis = tangent_at(cordon.points, root.parent_s)
        s_probe = min(root.length, max(2.0 * float(root.radii[0]), 0.01))
        d = point_at(root.points, s_probe) - root.origin
        d = d - axis * float(d @ axis)
        n = np.linalg.norm(d)
        if n < 1e-9:
            return "intermediate"
        angle = np.degrees(np.arccos(np.clip(d[2] / n, -1.0, 1.0)))  # 0 = straight up
        if angle <= p.alpha_dorsal_deg / 2.0:
            return "dorsal"
        if angle >= 180.0 - p.alpha_ventral_deg / 2.0:
            return "ventral"
        return "intermediate"

    # ------------------------------------------------------------ cutting
    def cut(self, organ_id: int, s: float) -> CutRecord:
        """Cut organ at arc length s: the part above the cut and everything growing on it is removed."""
        o = self.organs[organ_id]
        s = float(np.clip(s, 0.0, o.length))
        point = point_at(o.points, s)
        removed: list[int] = []
        for c in self.children(organ_id):
            if c.parent_s >= s:
                removed.append(c.id)
                removed.extend(self.descendants(c.id))
        for r in removed:
            del self.organs[r]
        if s <= 1e-4:
            removed.append(organ_id)
            removed.extend(self.descendants(organ_id))
            for r in [organ_id, *self.descendants(organ_id)]:
                self.organs.pop(r, None)
        else:
            o.points, o.radii = truncate(o.points, o.radii, s)
        self.version += 1
        return CutRecord(organ_id, o.kind, s, point, removed)

    def attach_parent_s(self) -> None:
        """Set parent_s of every non-node organ from the closest parent point to its origin."""
        for o in self.organs.values():
            if o.parent is not None and o.kind != "node":
                o.parent_s, _, _ = closest_on_polyline(self.organs[o.parent].points, o.origin)

    def copy(self) -> Vine:
        return Vine(self.name, {k: o.copy() for k, o in self.organs.items()}, self.structures, self.seed,
                    self.version)

    def summary(self) -> dict:
        return {k: len(self.of_kind(k)) for k in ORGAN_CLASSES}


def node_geometry(cane: Organ, s: float, half_length: float = 0.005, swell: float = 1.4) -> tuple[np.ndarray,
                                                                                                   np.ndarray]:
    """Points and radii of a node swelling centred at arc length s on a cane."""
    s0, s1 = max(0.0, s - half_length), min(cane.length, s + half_length)
    ss = np.array([s0, (s0 + s1) / 2.0, s1])
    pts = np.array([point_at(cane.points, v) for v in ss])
    r = np.array([value_at(cane.points, cane.radii, v) for v in ss]) * swell
    r[0] *= 0.8
    r[-1] *= 0.8
    return pts, r
