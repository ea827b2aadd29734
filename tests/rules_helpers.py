"""Small plant graphs built by hand for the rules tests (a base_link-like frame: x towards the vine, y along the
row, z up; the cordon runs along y at x = 0.4 m, z = 0.45 m, 50 mm thick)."""

from __future__ import annotations

import numpy as np

from perception.plant_graph import graph_from_organs
from perception.plant_types import Organ, PlantGraph

CORDON_Z = 0.45
CORDON_X = 0.40
CORDON_D = 0.05
UP = np.array([0.0, 0.0, 1.0])
ROW = np.array([0.0, 1.0, 0.0])
VIEW = np.array([1.0, 0.0, 0.0])


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def straight(a, direction, length: float, n: int = 31) -> np.ndarray:
    a = np.asarray(a, float)
    return a + np.linspace(0.0, length, n)[:, None] * unit(direction)[None, :]


class Builder:
    """Organs with ids from 1; the cordon is organ 1."""

    def __init__(self) -> None:
        self.organs: dict[int, Organ] = {}
        self.next_id = 1
        self.cordon = self.add("cordon", np.array([[CORDON_X, y, CORDON_Z] for y in np.linspace(-0.3, 0.3, 61)]),
                               CORDON_D, None, 0.0)

    def add(self, cls: str, axis: np.ndarray, diameter: float, parent: int | None, parent_s: float) -> int:
        oid = self.next_id
        self.next_id += 1
        self.organs[oid] = Organ(oid, cls, axis, np.full(len(axis), diameter), parent, parent_s)
        return oid

    def on_cordon(self, cls: str, y: float, direction, length: float, diameter: float) -> int:
        """An arm / spur / cane growing from the cordon axis at row position ``y``."""
        origin = np.array([CORDON_X, y, CORDON_Z])
        return self.add(cls, straight(origin, direction, length), diameter, 1, y + 0.3)

    def on(self, parent: int, cls: str, s: float, direction, length: float, diameter: float) -> int:
        """An organ growing from ``parent`` at arc length ``s`` along it."""
        origin = self.organs[parent].point_at(s)
        return self.add(cls, straight(origin, direction, length), diameter, parent, s)

    def nodes(self, cane: int, at: list[float]) -> list[int]:
        c = self.organs[cane]
        out = []
        for s in at:
            t = c.tangent_at(s)
            p = c.point_at(s)
            out.append(self.add("node", np.array([p - 0.004 * t, p + 0.004 * t]), 1.4 * c.radius * 2, cane, s))
        return out

    def graph(self) -> PlantGraph:
        return graph_from_organs(self.organs, up=UP, row=ROW, view=VIEW)


def spur_region(y: float = 0.0, lean=(0.0, 0.5, 1.0), cane_d: float = 0.010, nodes=(0.03, 0.09, 0.16, 0.24),
                second_cane_s: float | None = 0.08, spur_length: float = 0.10) -> tuple[Builder, dict]:
    """A dorsal spur (12 mm) with its basal cane growing at s = 0.03 (leaning ``lean``: with the default 26.6 deg
    it leaves the spur's surface 13.4 mm along itself and emerges at s = 0.042) and a second cane at
    ``second_cane_s`` leaning the other way (emerging 12 mm higher)."""
    b = Builder()
    spur = b.on_cordon("spur", y, UP, spur_length, 0.012)
    cane = b.on(spur, "cane", 0.03, lean, 0.30, cane_d)
    ids = {"spur": spur, "cane": cane, "nodes": b.nodes(cane, list(nodes))}
    if second_cane_s is not None:
        ids["cane2"] = b.on(spur, "cane", second_cane_s, (0.0, -0.5, 1.0), 0.25, 0.008)
        b.nodes(ids["cane2"], [0.04, 0.1])
    return b, ids
