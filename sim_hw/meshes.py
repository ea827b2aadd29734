"""Triangle meshes of the vine organs and the trellis, with a label per triangle for rendering."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.types import CLASS_IDS
from sim_hw.vine import Organ, Structures, Vine

# Material of a triangle: vine organs carry their class; the rest is background with a material id.
MAT_VINE, MAT_GROUND, MAT_POST, MAT_WIRE = 0, 1, 2, 3

# Bark colours (albedo, 0-1). Dormant wood of every organ is brown-grey bark: old wood (cordon, arm) greyer, the
# year's canes warmer, but the ranges overlap so that a colour never names a class (a network trained on these
# renders must learn shape, as it must on a photo). Each organ draws its colour between the two ends of its class'
# range; a node is a swelling of its cane's bark, a little darker.
BARK_RANGES = {
    "cordon": ((0.30, 0.27, 0.24), (0.52, 0.44, 0.36)),
    "arm": ((0.32, 0.28, 0.24), (0.56, 0.45, 0.35)),
    "spur": ((0.34, 0.29, 0.24), (0.60, 0.47, 0.35)),
    "cane": ((0.38, 0.30, 0.23), (0.64, 0.49, 0.36)),
}
NODE_DARKER = 0.88
MATERIAL_COLOURS = {MAT_GROUND: (0.42, 0.36, 0.29), MAT_POST: (0.55, 0.52, 0.47), MAT_WIRE: (0.70, 0.71, 0.73)}


@dataclass
class SceneMesh:
    """All triangles of a scene with per-triangle labels."""

    vertices: np.ndarray  # (V, 3) float32
    triangles: np.ndarray  # (T, 3) uint32
    instance: np.ndarray  # (T,) uint16 organ id, 0 for background
    klass: np.ndarray  # (T,) uint8 class id (perception.types.CLASS_IDS), 0 for background
    material: np.ndarray  # (T,) uint8
    albedo: np.ndarray  # (T, 3) float32
    radius: np.ndarray  # (T,) float32 organ radius at the triangle (m), 0 for background


def tube(points: np.ndarray, radii: np.ndarray, sides: int = 10, caps: bool = True) -> tuple[np.ndarray, np.ndarray,
                                                                                             np.ndarray]:
    """Vertices, triangles and per-triangle radius of a tube along a polyline (parallel-transport frames)."""
    n = len(points)
    t = np.zeros_like(points)
    t[1:-1] = points[2:] - points[:-2]
    t[0] = points[1] - points[0]
    t[-1] = points[-1] - points[-2]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0][2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(t[0], ref)
    u /= np.linalg.norm(u)
    us = np.empty_like(points)
    for k in range(n):
        if k:
            u = u - t[k] * (u @ t[k])
            nu = np.linalg.norm(u)
            u = u / nu if nu > 1e-9 else us[k - 1]
        us[k] = u
    vs = np.cross(t, us)
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ca, sa = np.cos(ang), np.sin(ang)
    ring = points[:, None, :] + radii[:, None, None] * (ca[None, :, None] * us[:, None, :] + sa[None, :, None] * vs[:, None, :])
    verts = ring.reshape(-1, 3)
    i = np.arange(n - 1)[:, None]
    j = np.arange(sides)[None, :]
    a = i * sides + j
    b = i * sides + (j + 1) % sides
    c = a + sides
    d = b + sides
    tris = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    rad = np.concatenate([np.repeat((radii[:-1] + radii[1:]) / 2, sides)] * 2)
    if caps:
        base = len(verts)
        verts = np.vstack([verts, points[0], points[-1]])
        j0 = np.arange(sides)
        cap0 = np.stack([np.full(sides, base), (j0 + 1) % sides, j0], -1)
        last = (n - 1) * sides
        cap1 = np.stack([np.full(sides, base + 1), last + j0, last + (j0 + 1) % sides], -1)
        tris = np.vstack([tris, cap0, cap1])
        rad = np.concatenate([rad, np.full(sides, radii[0]), np.full(sides, radii[-1])])
    return verts, tris, rad


def box(center: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * h + c
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners, faces


def organ_sides(o: Organ) -> int:
    return 16 if o.kind == "cordon" else 10 if o.kind in ("arm", "spur") else 8


def organ_colour(o: Organ, colours: dict[int, np.ndarray], seed: int) -> np.ndarray:
    """An organ's bark albedo: drawn in its class' range (``BARK_RANGES``) by a generator of its id and the vine's
    seed (the same vine renders alike in every process); a node takes its cane's, ``NODE_DARKER`` times."""
    if o.kind == "node" and o.parent in colours:
        return np.clip(colours[o.parent] * NODE_DARKER, 0.0, 1.0)
    rng = np.random.default_rng(o.id * 7919 + seed)
    lo, hi = (np.array(c) for c in BARK_RANGES.get(o.kind, BARK_RANGES["cane"]))
    return np.clip(lo + rng.uniform() * (hi - lo) + rng.normal(0.0, 0.015, 3), 0.0, 1.0)


def build_scene_mesh(vine: Vine, ground_half_size: float = 4.0) -> SceneMesh:
    verts: list[np.ndarray] = []
    tris: list[np.ndarray] = []
    inst: list[np.ndarray] = []
    klass: list[np.ndarray] = []
    mat: list[np.ndarray] = []
    alb: list[np.ndarray] = []
    rad: list[np.ndarray] = []
    count = 0

    def add(v: np.ndarray, t: np.ndarray, organ: int, cls: int, m: int, colour: np.ndarray, r: np.ndarray) -> None:
        nonlocal count
        verts.append(v)
        tris.append(t + count)
        count += len(v)
        inst.append(np.full(len(t), organ, np.uint16))
        klass.append(np.full(len(t), cls, np.uint8))
        mat.append(np.full(len(t), m, np.uint8))
        alb.append(np.tile(colour, (len(t), 1)))
        rad.append(r)

    colours: dict[int, np.ndarray] = {}
    for o in sorted(vine.organs.values(), key=lambda o: (o.kind == "node", o.id)):  # a node after its cane
        v, t, r = tube(o.points, o.radii, organ_sides(o))
        colours[o.id] = organ_colour(o, colours, vine.seed or 0)
        add(v, t, o.id, CLASS_IDS[o.kind], MAT_VINE, colours[o.id], r)
    s: Structures = vine.structures
    wire_pts = np.array([[s.wire_x[0], 0.0, s.wire_height], [s.wire_x[1], 0.0, s.wire_height]])
    v, t, _ = tube(wire_pts, np.full(2, s.wire_radius), 6)
    add(v, t, 0, 0, MAT_WIRE, np.array(MATERIAL_COLOURS[MAT_WIRE]), np.zeros(len(t)))
    for x in s.post_x:
        v, t = box(np.array([x, 0.0, s.post_height / 2]), np.array([s.post_size, s.post_size, s.post_height]))
        add(v, t, 0, 0, MAT_POST, np.array(MATERIAL_COLOURS[MAT_POST]), np.zeros(len(t)))
    g = ground_half_size
    v = np.array([[-g, -g, 0.0], [g, -g, 0.0], [g, g, 0.0], [-g, g, 0.0]])
    t = np.array([[0, 1, 2], [0, 2, 3]])
    add(v, t, 0, 0, MAT_GROUND, np.array(MATERIAL_COLOURS[MAT_GROUND]), np.zeros(2))
    return SceneMesh(
        np.vstack(verts).astype(np.float32),
        np.vstack(tris).astype(np.uint32),
        np.concatenate(inst),
        np.concatenate(klass),
        np.concatenate(mat),
        np.vstack(alb).astype(np.float32),
        np.concatenate(rad).astype(np.float32),
    )
