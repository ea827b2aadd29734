"""Seeded procedural spur-pruned cordon vines: same seed, same vine."""

from __future__ import annotations

import numpy as np

from sim_hw.config import ProceduralVineConfig
from sim_hw.geometry import closest_on_polyline, point_at, tangent_at, value_at
from sim_hw.vine import Organ, Structures, Vine, node_geometry

UP = np.array([0.0, 0.0, 1.0])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else UP.copy()


def _rotate_towards(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    return _unit((1.0 - w) * a + w * b)


class _Builder:
    def __init__(self, cfg: ProceduralVineConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.organs: dict[int, Organ] = {}
        self.next_id = 1

    def u(self, r: tuple[float, float]) -> float:
        return float(self.rng.uniform(r[0], r[1]))

    def add(self, kind: str, pts: np.ndarray, radii: np.ndarray, parent: int | None, parent_s: float) -> Organ:
        o = Organ(self.next_id, kind, np.asarray(pts, float), np.asarray(radii, float), parent, float(parent_s))
        self.organs[o.id] = o
        self.next_id += 1
        return o

    # -------------------------------------------------------------- shapes
    def grow(self, start: np.ndarray, d0: np.ndarray, target: np.ndarray, length: float, step: float,
             bend: float, wobble_deg: float) -> np.ndarray:
        """A polyline that starts along d0 and bends towards target direction."""
        n = max(2, int(np.ceil(length / step)))
        pts = [start]
        d = _unit(d0)
        for _ in range(n):
            d = _rotate_towards(d, target, bend)
            jitter = self.rng.normal(0.0, np.radians(wobble_deg), 3)
            d = _unit(d + jitter)
            pts.append(pts[-1] + d * (length / n))
        return np.array(pts)

    def cane(self, parent: Organ, s: float, direction: np.ndarray, diameter_mm: float, length: float,
             side: float = 0.0) -> Organ:
        """A cane from ``parent`` at arc length ``s``, bending towards ``direction``, with its nodes.

        ``side`` (+1 / -1) makes the cane leave its parent from a bud on that side, across the row (grapevine buds
        alternate sides along a shoot): it starts 35-60 deg off the parent's axis, so that it comes out of the
        parent's wood within a centimetre of where it grows. With 0 it starts along the parent's axis bent towards
        ``direction`` (a cane straight from the cordon)."""
        start = point_at(parent.points, s)
        t = tangent_at(parent.points, s)
        if side:
            lateral = np.array([1.0, 0.0, 0.0]) - t[0] * t  # the row's direction across the parent
            if np.linalg.norm(lateral) < 1e-6:
                lateral = np.array([0.0, 0.0, 1.0]) - t[2] * t
            lateral = _unit(lateral) * np.sign(side)
            twist = np.radians(self.rng.uniform(-30.0, 30.0))  # the bud's azimuth around the parent
            lateral = np.cos(twist) * lateral + np.sin(twist) * np.cross(t, lateral)
            a = np.radians(self.rng.uniform(35.0, 60.0))
            d0 = _unit(np.cos(a) * t + np.sin(a) * lateral)
        else:
            d0 = _rotate_towards(t, direction, 0.6)
        pts = self.grow(start, d0, direction, length, 0.03, 0.35, 2.5)
        r0 = diameter_mm / 2000.0
        radii = np.linspace(r0, 0.5 * r0, len(pts))
        cane = self.add("cane", pts, radii, parent.id, s)
        s_node = _exit_s(cane, parent) + self.u(self.cfg.first_node_m)
        while s_node < cane.length - 0.01:
            npts, nr = node_geometry(cane, s_node)
            self.add("node", npts, nr, cane.id, s_node)
            s_node += self.u(self.cfg.node_spacing_m)
        return cane

    def cane_direction(self, location: str, neighbour_dx: float | None) -> np.ndarray:
        cfg, rng = self.cfg, self.rng
        az = rng.uniform(0, 2 * np.pi)
        p_down = 0.5 if location == "ventral" else cfg.downward_probability
        roll = rng.uniform()
        if roll < p_down:
            tilt = np.radians(rng.uniform(0, 40))
            return _unit(np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)]))
        if neighbour_dx is not None and roll < p_down + cfg.crossing_probability:
            tilt = np.radians(rng.uniform(25, 40))
            return _unit(np.array([np.sign(neighbour_dx) * np.sin(tilt), rng.normal(0, 0.1), np.cos(tilt)]))
        if roll < p_down + cfg.crossing_probability + cfg.leaning_probability:
            tilt = np.radians(rng.uniform(30, 60))
        else:
            tilt = np.radians(abs(rng.normal(0, 9)))
        return _unit(np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)]))


def _exit_s(cane: Organ, parent: Organ, step: float = 0.001) -> float:
    """Arc length along ``cane`` where its axis comes out of ``parent``'s wood (0 when it starts outside)."""
    for s in np.arange(0.0, cane.length, step):
        s_par, d, _ = closest_on_polyline(parent.points, point_at(cane.points, float(s)))
        if d >= value_at(parent.points, parent.radii, s_par):
            return float(s)
    return float(cane.length)


def _spread(rng: np.random.Generator, lo: float, hi: float, n: int, gap: float) -> list[float]:
    """``n`` sorted positions in [lo, hi], at least ``gap`` apart (closer when the span cannot hold them)."""
    if n <= 1:
        return [float(rng.uniform(lo, hi))] if n else []
    gap = min(gap, (hi - lo) / (n - 1))
    u = np.sort(rng.uniform(0.0, max((hi - lo) - gap * (n - 1), 0.0), n))
    return [float(lo + u[i] + i * gap) for i in range(n)]


def generate_vine(cfg: ProceduralVineConfig, seed: int) -> Vine:
    """Build a procedural vine; deterministic in (cfg, seed)."""
    rng = np.random.default_rng(seed)
    b = _Builder(cfg, rng)
    cordon_r = b.u(cfg.cordon_diameter_mm) / 2000.0
    wire_r = 0.0015
    z_c = cfg.wire_height_m + wire_r + cordon_r

    # Region positions along each side, measured from the trunk head.
    sides: list[list[float]] = []
    for _ in range(cfg.sides):
        n = int(rng.integers(cfg.regions_per_side[0], cfg.regions_per_side[1] + 1))
        xs = [b.u((0.07, 0.12))]
        for _ in range(n - 1):
            gap = b.u(cfg.region_spacing_m)
            if rng.uniform() < cfg.close_pair_probability:
                gap = b.u((0.03, 0.06))
            xs.append(xs[-1] + gap)
        sides.append(xs)

    # Trunk head position: centre the working side(s) on x = 0 in front of the robot.
    if cfg.sides == 1:
        head_x = -(sides[0][-1] + 0.05) / 2.0 - 0.05
        directions = [1.0]
    else:
        head_x = 0.0
        directions = [-1.0, 1.0]
    cordons: list[tuple[Organ, float, list[float]]] = []
    for k, (sign, xs) in enumerate(zip(directions, sides, strict=True)):
        length = xs[-1] + 0.08
        n = max(3, int(length / 0.04))
        xs_c = np.linspace(0.0, length, n)
        wav = rng.normal(0, 0.003, (n, 2))
        wav[0] = 0.0
        pts = np.column_stack([head_x + sign * xs_c, wav[:, 0], z_c + wav[:, 1] - 0.01 * (xs_c / length) ** 2])
        radii = np.linspace(cordon_r, 0.85 * cordon_r, n)
        offset = 0.0
        if k == 0:  # the trunk rises from the ground into the first cordon, bending over the wire
            trunk_z = np.linspace(0.0, z_c - 0.08, 8)
            trunk = np.column_stack([np.full(8, head_x - sign * 0.01), rng.normal(0, 0.004, 8), trunk_z])
            bend = np.array([[head_x - sign * 0.005, 0.0, z_c - 0.03]])
            pts = np.vstack([trunk, bend, pts])
            radii = np.concatenate([np.full(9, cordon_r * 1.15), radii])
            offset = float(np.sum(np.linalg.norm(np.diff(pts[:10], axis=0), axis=1)))
        cordon = b.add("cordon", pts, radii, None, 0.0)
        cordons.append((cordon, offset, xs))

    for cordon, offset, xs in cordons:
        for i, x in enumerate(xs):
            s = offset + x
            _region(b, cordon, s, cordon_r, xs, i)

    span = [min(o.points[:, 0].min() for o in b.organs.values()), max(o.points[:, 0].max() for o in b.organs.values())]
    structures = Structures(
        wire_height=cfg.wire_height_m,
        wire_radius=wire_r,
        wire_x=(span[0] - 0.3, span[1] + 0.3),
        post_x=(span[0] - 0.3, span[1] + 0.3),
        post_height=cfg.wire_height_m + 0.6,
    )
    vine = Vine(f"procedural-{seed}", b.organs, structures, seed)
    vine.validate()
    return vine


def _region(b: _Builder, cordon: Organ, s: float, cordon_r: float, xs: list[float], i: int) -> None:
    cfg, rng = b.cfg, b.rng
    loc = rng.choice(["dorsal", "intermediate", "ventral"], p=np.array(cfg.location_weights) / sum(cfg.location_weights))
    if loc == "dorsal":
        phi = np.radians(rng.uniform(-40, 40))
    elif loc == "intermediate":
        phi = np.radians(rng.uniform(72, 108)) * rng.choice([-1.0, 1.0])
    else:
        phi = np.radians(rng.uniform(145, 180)) * rng.choice([-1.0, 1.0])
    emerge = _unit(np.array([rng.normal(0, 0.1), -np.sin(phi), np.cos(phi)]))
    start = point_at(cordon.points, s)
    root_kind = rng.choice(["spur", "arm", "cane"], p=np.array(cfg.root_weights) / sum(cfg.root_weights))
    neighbour_dx = None
    if len(xs) > 1:
        j = i + 1 if i + 1 < len(xs) else i - 1
        neighbour_dx = xs[j] - xs[i]
    n_canes = int(rng.integers(cfg.canes_per_region[0], cfg.canes_per_region[1] + 1))
    basal_d = b.u(cfg.basal_cane_diameter_mm)
    target = UP if loc != "ventral" else _unit(np.array([0.0, -0.3, -1.0]))

    if root_kind == "cane":  # a new region: one cane straight from the cordon
        b.cane(cordon, s, b.cane_direction(loc, neighbour_dx) if loc != "dorsal" else _rotate_towards(
            emerge, b.cane_direction(loc, neighbour_dx), 0.7), basal_d, b.u(cfg.cane_length_m))
        return

    if root_kind == "spur":
        length = cordon_r + b.u(cfg.spur_length_m)
        pts = b.grow(start, emerge, target, length, 0.012, 0.25, 2.0)
        r = b.u(cfg.spur_diameter_mm) / 2000.0
        root = b.add("spur", pts, np.linspace(r, 0.85 * r, len(pts)), cordon.id, s)
        positions = _spread(rng, cordon_r + 0.25 * (length - cordon_r), length * 0.97, n_canes, cfg.bud_gap_m)
    else:
        length = cordon_r + b.u(cfg.arm_length_m)
        pts = b.grow(start, emerge, target, length, 0.015, 0.2, 3.0)
        r = b.u(cfg.arm_diameter_mm) / 2000.0
        root = b.add("arm", pts, np.linspace(r, 0.8 * r, len(pts)), cordon.id, s)
        # The replacement cane grows low on the arm; the old spur (or canes) sits at its end.
        positions = [rng.uniform(cordon_r + 0.25 * (length - cordon_r), cordon_r + 0.55 * (length - cordon_r))]
        if n_canes > 1 and rng.uniform() < 0.6:
            spur_len = b.u(cfg.spur_length_m) * 0.7
            sp_s = length * 0.96
            sp_pts = b.grow(point_at(root.points, sp_s), tangent_at(root.points, sp_s), UP, spur_len, 0.01, 0.3, 2.0)
            sr = b.u(cfg.spur_diameter_mm) / 2000.0
            spur = b.add("spur", sp_pts, np.linspace(sr, 0.85 * sr, len(sp_pts)), root.id, sp_s)
            first_side = rng.choice([-1.0, 1.0])
            for k, sc in enumerate(_spread(rng, 0.25 * spur_len, spur_len * 0.95, n_canes - 1, cfg.bud_gap_m)):
                d = b.u(cfg.cane_diameter_mm) * (0.9 if k else 1.0)
                b.cane(spur, sc, b.cane_direction(loc, neighbour_dx), d, b.u(cfg.cane_length_m),
                       side=first_side * (-1.0) ** k)
            n_canes = 1
        else:
            positions += _spread(rng, min(max(length * 0.6, positions[0] + cfg.bud_gap_m), length * 0.97), length * 0.97,
                                 n_canes - 1, cfg.bud_gap_m)
        positions = sorted(positions)
    first_side = rng.choice([-1.0, 1.0])
    for k, pos in enumerate(positions[:n_canes]):
        d = basal_d if k == 0 else b.u(cfg.cane_diameter_mm)
        b.cane(root, float(pos), b.cane_direction(loc, neighbour_dx), d, b.u(cfg.cane_length_m),
               side=first_side * (-1.0) ** k)
