"""Hand-written YAML vines (format documented in examples/vines/README.md) and the common loader."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from core.yaml_file import read_yaml_file
from perception.types import ORGAN_CLASSES
from sim_hw.config import ProceduralVineConfig
from sim_hw.procedural import generate_vine
from sim_hw.vine import Organ, Structures, Vine, VineError, node_geometry


def _num_list(value: Any, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise VineError(f"{where}: expected numbers, got {value!r}") from None
    return arr


def vine_from_dict(data: Any, name: str = "vine") -> Vine:
    """Build and validate a vine from the parsed YAML mapping; errors name the organ and the field."""
    if not isinstance(data, dict):
        raise VineError(f"{name}: the file must hold a mapping with an 'organs' list")
    unknown = set(data) - {"name", "organs", "wire", "posts", "regions"}
    if unknown:
        raise VineError(f"{name}: unknown top-level key(s) {sorted(unknown)}")
    name = str(data.get("name", name))
    organs_raw = data.get("organs")
    if not isinstance(organs_raw, list) or not organs_raw:
        raise VineError(f"{name}.organs: expected a non-empty list of organs")
    organs: dict[int, Organ] = {}
    nodes: list[tuple[int, dict, str]] = []
    for i, raw in enumerate(organs_raw):
        where = f"{name}.organs[{i}]"
        oid, kind, parent = _organ_header(raw, where, organs, nodes)
        if kind == "node":
            if "at_m" not in raw:
                raise VineError(f"{where}.at_m: a node needs its arc length along the parent cane (m)")
            nodes.append((oid, raw, where))
            continue
        organs[oid] = _organ_of(raw, where, oid, kind, parent)
    vine = Vine(name, organs, _structures(data, name))
    vine.validate()
    vine.attach_parent_s()
    for oid, raw, where in nodes:
        organs[oid] = _node_of(raw, where, oid, organs)
    vine.validate()
    return vine


def _organ_header(raw: Any, where: str, organs: dict[int, Organ], nodes: list[tuple[int, dict, str]]) -> tuple[Any, Any, Any]:
    """(id, class, parent) of an organs: entry, checked: known keys, an unused id, a known class, an integer parent."""
    if not isinstance(raw, dict):
        raise VineError(f"{where}: expected a mapping")
    unknown = set(raw) - {"id", "class", "parent", "points", "radius_mm", "at_m"}
    if unknown:
        raise VineError(f"{where}: unknown key(s) {sorted(unknown)}")
    oid = raw.get("id")
    if not isinstance(oid, int) or isinstance(oid, bool) or not 1 <= oid <= 65534:
        raise VineError(f"{where}.id: expected an integer in 1..65534, got {oid!r}")
    if oid in organs or any(n[0] == oid for n in nodes):
        raise VineError(f"{where}.id: duplicate id {oid}")
    kind = raw.get("class")
    if kind not in ORGAN_CLASSES:
        raise VineError(f"{where}.class: expected one of {', '.join(ORGAN_CLASSES)}, got {kind!r}")
    parent = raw.get("parent")
    if parent is not None and (not isinstance(parent, int) or isinstance(parent, bool)):
        raise VineError(f"{where}.parent: expected an organ id (integer), got {parent!r}")
    return oid, kind, parent


def _organ_of(raw: dict, where: str, oid: Any, kind: Any, parent: Any) -> Organ:
    """The organ (not a node) of an organs: entry: its points (m) and radii (mm in the file), checked."""
    pts = _num_list(raw.get("points"), f"{where}.points")
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise VineError(f"{where}.points: expected a list of at least 2 [x, y, z] points (m)")
    if "radius_mm" not in raw:
        raise VineError(f"{where}.radius_mm: missing (one value, or one per point, in mm)")
    r = _num_list(raw["radius_mm"], f"{where}.radius_mm") / 1000.0
    if r.ndim == 0:
        r = np.full(len(pts), float(r))
    if r.shape != (len(pts),):
        raise VineError(f"{where}.radius_mm: expected 1 or {len(pts)} values, got {r.size}")
    return Organ(oid, kind, pts, r, parent)


def _node_of(raw: dict, where: str, oid: int, organs: dict[int, Organ]) -> Organ:
    """The node of an organs: entry on its parent cane at its at_m (m along the cane), checked."""
    parent = raw.get("parent")
    if parent not in organs:
        raise VineError(f"{where}.parent: organ {parent!r} does not exist (a node needs its cane)")
    cane = organs[parent]
    if cane.kind != "cane":
        raise VineError(f"{where}.parent: a node grows on a cane, organ {parent} is a {cane.kind}")
    at = raw["at_m"]
    if not isinstance(at, int | float) or isinstance(at, bool) or not 0.0 <= at <= cane.length:
        raise VineError(f"{where}.at_m: expected a number in [0, {cane.length:.3f}] m (the cane length), got {at!r}")
    pts, r = node_geometry(cane, float(at))
    return Organ(oid, "node", pts, r, parent, float(at))


def _structures(data: dict, name: str) -> Structures:
    wire = data.get("wire", {}) or {}
    if not isinstance(wire, dict):
        raise VineError(f"{name}.wire: expected a mapping with height_m, radius_m, x_range_m")
    s = Structures()
    try:
        height = float(wire.get("height_m", s.wire_height))
        radius = float(wire.get("radius_m", s.wire_radius))
        x_range = tuple(float(v) for v in wire.get("x_range_m", s.wire_x))
        posts = tuple(float(v) for v in data.get("posts", list(x_range)))
    except (TypeError, ValueError) as e:
        raise VineError(f"{name}.wire/posts: expected numbers ({e})") from None
    if len(x_range) != 2 or x_range[0] >= x_range[1]:
        raise VineError(f"{name}.wire.x_range_m: expected [x_min, x_max] with x_min < x_max")
    if not 0.1 <= height <= 3.0:
        raise VineError(f"{name}.wire.height_m: expected 0.1..3.0 m, got {height}")
    return Structures(height, radius, x_range, posts, s.post_size, height + 0.6)


def read_vine_data(path: str | Path) -> Any:
    """The parsed YAML of a vine file; VineError (one line naming the file) for a missing, unreadable, binary or
    non-UTF-8 file, a directory, bad YAML or a file that does not hold a mapping."""
    data = read_yaml_file(path, "vine file", VineError)
    if not isinstance(data, dict):
        got = "nothing" if data is None else f"a {type(data).__name__}"
        raise VineError(f"{path}: expected a mapping with an 'organs' list, the file holds {got}")
    return data


def load_vine_file(path: str | Path) -> Vine:
    p = Path(path)
    data = read_vine_data(p)
    try:
        return vine_from_dict(data, name=p.stem)
    except VineError as e:
        raise VineError(f"{p}: {e}") from None


def load_vine(spec: str | None, seed: int, procedural: ProceduralVineConfig | None = None) -> Vine:
    """The one loader: a YAML path, ``procedural:SEED``, or None for the procedural vine of ``seed``."""
    if spec is None or spec == "" or spec.startswith("procedural:"):
        s = seed
        if spec:
            try:
                s = int(spec.split(":", 1)[1])
            except ValueError:
                raise VineError(f"vine spec {spec!r}: expected procedural:SEED with an integer seed") from None
        try:
            return generate_vine(procedural or ProceduralVineConfig(), s)
        except VineError as e:  # the sim.procedural ranges drew an implausible vine
            raise VineError(f"procedural:{s} (sim.procedural): {e}") from None
    return load_vine_file(spec)
