"""The planning collision world (python-fcl): the arm and the shears against the ground, the trellis, an
optional plane in front of the vine, and the vine itself as spheres on a voxel grid of a point cloud.

Everything is expressed in ``base_link``. The jaws may *touch* wood near a cut (``robot.shears.touch``, shears.md
section 2): a vine sphere whose centre, a perceived surface point, lies no deeper in a jaw than the touch depth less
``touch_margin_m`` (strict mode: at least ``touch_margin_m`` outside it), while the blade centre is within the engage
radius less ``touch_radius_margin_m`` of an allowed point (the cut being engaged). Farther on the way off or onto a
cut (``exempt_start``, ``exempt_end``), a jaw sliding along wood it lay against there may brush that wood's spheres,
their centres at least ``touch_margin_m`` outside it: the padding, not the wood. Every other contact counts.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator
from dataclasses import dataclass

import fcl
import numpy as np
from scipy.spatial import cKDTree

from core.frames import BASE, SHEARS_TCP
from planning.config import CollisionConfig
from planning.robot_model import ARM_LINKS, CollisionBody, RobotModel, fcl_geometry
from planning.shears_model import is_jaw

_CHAIN = {name: i for i, name in enumerate(ARM_LINKS)}


def _tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(T[:3, :3], T[:3, 3])


def _chain_index(frame: str) -> int:
    return _CHAIN.get(frame, len(ARM_LINKS))  # tool frames sit after the bracelet


@dataclass
class Obstacle:
    name: str
    kind: str  # vine / ground / wire / post / plane / box / keepout
    center: np.ndarray


class CollisionWorld:
    """Collision checks and clearance for configurations of the arm."""

    def __init__(self, robot: RobotModel, cfg: CollisionConfig | None = None) -> None:
        self.robot = robot
        self.cfg = cfg or CollisionConfig()
        self._bodies = list(robot.collision_bodies)
        self._centres = np.zeros((len(self._bodies), 3))  # body origins at the last placed configuration
        self._placed = np.tile(np.eye(4), (len(self._bodies), 1, 1))  # the bodies' poses there
        self._placed_q = np.zeros(7)
        self._placed_tcp: np.ndarray | None = None  # the blade centre there, once computed
        self._arm_geoms: list[fcl.CollisionGeometry] = []
        self._arm_objs: list[fcl.CollisionObject] = []
        self._arm_index: dict[int, int] = {}
        for i, b in enumerate(self._bodies):
            g = fcl_geometry(b)
            o = fcl.CollisionObject(g, fcl.Transform())
            self._arm_geoms.append(g)
            self._arm_objs.append(o)
            self._arm_index[id(g)] = i
        self._jaw_idx = [i for i, b in enumerate(self._bodies) if is_jaw(b.name)]
        # base_link and shoulder_link cannot move into the world (joint_1 only spins the shoulder about the
        # base axis); they are checked for self-collision only.
        fixed = (BASE, "shoulder_link")
        self._other_idx = [i for i, b in enumerate(self._bodies) if not is_jaw(b.name) and b.frame not in fixed]
        self._arm_manager = fcl.DynamicAABBTreeCollisionManager()
        self._arm_manager.registerObjects(self._arm_objs)
        self._arm_manager.setup()
        self._moving_manager = fcl.DynamicAABBTreeCollisionManager()
        self._moving_manager.registerObjects([self._arm_objs[i] for i in self._other_idx])
        self._moving_manager.setup()
        self._req1 = fcl.CollisionRequest()
        self._self_pairs_ok = self._compute_allowed_self_pairs()
        n = len(self._bodies)
        self._self_pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if (i, j) not in self._self_pairs_ok]
        # A pair is handed to fcl only when the bodies' bounding spheres meet (an exact, cheap prefilter).
        self._pair_i = np.array([i for i, _ in self._self_pairs], int)
        self._pair_j = np.array([j for _, j in self._self_pairs], int)
        radius = np.array([b.bounding_radius for b in self._bodies])
        self._pair_reach = radius[self._pair_i] + radius[self._pair_j]
        self._static: list[tuple[fcl.CollisionGeometry, fcl.CollisionObject, Obstacle]] = []
        # The row keep-out: its cells (centres, column, height index), which are still in, and the boxes they make
        # (vertical runs of cells still in, merged along the row: a few objects for fcl instead of one per cell).
        self._keepout_centers = np.zeros((0, 3))
        self._keepout_column = np.zeros(0, int)
        self._keepout_level = np.zeros(0, int)
        self._keepout_in = np.zeros(0, bool)
        self._keepout_R = np.eye(3)
        self._keepout_across = 1
        self._keepout_boxes: list[tuple[fcl.CollisionGeometry, fcl.CollisionObject, Obstacle]] = []
        self._vine_centers = np.zeros((0, 3))
        self._vine_tree: cKDTree | None = None  # over the vine spheres' centres, built when first asked
        self._vine_radii = np.zeros(0)  # one per sphere
        self._vine_geoms: list[fcl.CollisionGeometry] = []
        self._vine_objs: list[fcl.CollisionObject] = []
        self._obstacle_of: dict[int, Obstacle] = {}
        self._vine_index: dict[int, int] = {}
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._dirty = True
        self.allowed_points = np.zeros((0, 3))
        self._start_q: np.ndarray | None = None
        self._start_pairs: set[tuple[str, str]] = set()
        self._start_radius = 0.0
        # Where the jaws slide on or off a cut (the start of a plan engaged on one, the end of an approach): the
        # configuration, the vine spheres the jaws were allowed to touch there, and the blade centre.
        self._anchors: dict[str, tuple[np.ndarray, set[int], np.ndarray]] = {}
        self._anchor_radius = 0.15
        # How far the blade centre may move from an anchor while its spheres stay allowed: a jaw slides along its own
        # length past wood lying against its face, farther than the allowance round the blade centre.
        shears = robot.config.shears
        self._slide_reach = max(self.cfg.allowed_radius_m, shears.blade.length_m, shears.hook.length_m)
        # The touch rule (``robot.shears.touch``) with the planner's margins: a jaw may touch any vine sphere whose centre
        # (a perceived surface point) lies no deeper in it than this (negative: that far outside), while the blade
        # centre is within the radius of a cut.
        touch = shears.touch
        self._touch_depth = (0.0 if touch.strict else touch.max_depth_m) - self.cfg.touch_margin_m
        self._touch_radius = touch.engage_radius_m - self.cfg.touch_radius_margin_m
        self.checks = 0
        self._shrunk_geoms: dict[tuple[int, float], fcl.CollisionGeometry | None] = {}  # tool_surely_collides' bodies

    # ------------------------------------------------------------------ building the world
    def _compute_allowed_self_pairs(self) -> set[tuple[int, int]]:
        """Pairs never checked: same or adjacent links in the chain, and pairs touching at q = 0 (designed
        contact at the joints)."""
        ok: set[tuple[int, int]] = set()
        n = len(self._bodies)
        for i in range(n):
            for j in range(i + 1, n):
                if abs(_chain_index(self._bodies[i].frame) - _chain_index(self._bodies[j].frame)) <= 1:
                    ok.add((i, j))
        self._place(np.zeros(7))
        for i in range(n):
            for j in range(i + 1, n):
                if (i, j) in ok:
                    continue
                res = fcl.CollisionResult()
                if fcl.collide(self._arm_objs[i], self._arm_objs[j], fcl.CollisionRequest(), res):
                    ok.add((i, j))
        return ok

    def _add_static(self, geom: fcl.CollisionGeometry, T: np.ndarray, name: str, kind: str) -> None:
        obj = fcl.CollisionObject(geom, _tf(T))
        self._static.append((geom, obj, Obstacle(name, kind, T[:3, 3].copy())))
        self._dirty = True

    def add_box(self, name: str, T_base_box: np.ndarray, size: tuple[float, float, float], kind: str = "box") -> None:
        self._add_static(fcl.Box(*size), np.asarray(T_base_box, float), name, kind)

    def add_ground(self, z_base: float) -> None:
        """The ground plane at height z (base frame), plus the configured margin."""
        T = np.eye(4)
        T[2, 3] = z_base + self.cfg.ground_margin_m - 0.5
        self._add_static(fcl.Box(20.0, 20.0, 1.0), T, "ground", "ground")

    def add_wire(self, p0: np.ndarray, p1: np.ndarray, radius: float) -> None:
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        d = p1 - p0
        length = float(np.linalg.norm(d))
        z = d / length
        x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T[:3, 3] = (p0 + p1) / 2
        self._add_static(fcl.Capsule(radius, length), T, "wire", "wire")

    def add_row_keepout(self, p0: np.ndarray, p1: np.ndarray, ground_z: float) -> int:
        """The row's plane under the wire from ``p0`` to ``p1`` (base frame) as cubes of ``row_keepout_cell_m``: from
        the ground up to ``row_keepout_below_wire_m`` under the wire, ``row_keepout_half_width_m`` either side of the
        wire's vertical plane, within ``local_radius_m`` of the base. The trunks stand there, under the cordon, where
        the detect poses do not look: an unseen trunk is free space to a perceived scene, so until a camera has seen
        through a cell (``keepout_centers``, ``clear_keepout``; ``PerceivedScene.see``) the arm keeps out of it.
        Returns how many cells were added."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        d = p1 - p0
        d[2] = 0.0
        length = float(np.linalg.norm(d))
        if length <= 0.0:
            raise ValueError(f"row keep-out: the wire from {p0.tolist()} to {p1.tolist()} is not horizontal in any direction")
        top = min(p0[2], p1[2]) - self.cfg.row_keepout_below_wire_m
        cell = self.cfg.row_keepout_cell_m
        if top - ground_z < cell:
            return 0
        x = d / length
        y = np.cross([0.0, 0.0, 1.0], x)
        half_w = self.cfg.row_keepout_half_width_m
        u = np.arange(cell / 2.0, length, cell)
        v = np.arange(-half_w + cell / 2.0, half_w, cell)
        w = np.arange(top - cell / 2.0, ground_z, -cell)
        U, V, W = np.meshgrid(u, v, w, indexing="ij")
        centers = p0[None, :2] + U.reshape(-1, 1) * x[None, :2] + V.reshape(-1, 1) * y[None, :2]
        centers = np.column_stack([centers, W.reshape(-1)])
        self._keepout_R = np.column_stack([x, y, [0.0, 0.0, 1.0]])
        self._keepout_across = len(v)
        keep = np.linalg.norm(centers, axis=1) <= self.cfg.local_radius_m + cell
        column = np.broadcast_to(np.arange(len(u) * len(v)).reshape(len(u), len(v), 1), U.shape).reshape(-1)
        level = np.broadcast_to(np.arange(len(w)).reshape(1, 1, -1), U.shape).reshape(-1)
        self._keepout_centers, self._keepout_column, self._keepout_level = centers[keep], column[keep], level[keep]
        self._keepout_in = np.ones(len(self._keepout_centers), bool)
        self._keepout_build()
        return len(self._keepout_centers)

    def _keepout_build(self) -> None:
        """Boxes over the keep-out cells still in: each column's vertical runs, runs alike in neighbouring columns
        along the row merged (a few objects for fcl instead of thousands)."""
        cell = self.cfg.row_keepout_cell_m
        self._keepout_boxes = []
        idx = np.flatnonzero(self._keepout_in)
        idx = idx[np.lexsort((self._keepout_level[idx], self._keepout_column[idx]))]
        runs: dict[tuple[int, int, int], list[tuple[int, int, int]]] = {}  # (across, top, bottom) -> (along, first, last)
        k = 0
        while k < len(idx):
            m = k
            while (m + 1 < len(idx) and self._keepout_column[idx[m + 1]] == self._keepout_column[idx[k]]
                   and self._keepout_level[idx[m + 1]] == self._keepout_level[idx[m]] + 1):
                m += 1
            along, across = divmod(int(self._keepout_column[idx[k]]), self._keepout_across)
            key = (across, int(self._keepout_level[idx[k]]), int(self._keepout_level[idx[m]]))
            runs.setdefault(key, []).append((along, int(idx[k]), int(idx[m])))
            k = m + 1
        for (_, top, bottom), cols in runs.items():
            cols.sort()
            a = 0
            while a < len(cols):
                b = a
                while b + 1 < len(cols) and cols[b + 1][0] == cols[b][0] + 1:
                    b += 1
                corners = self._keepout_centers[[cols[a][1], cols[a][2], cols[b][1], cols[b][2]]]
                T = np.eye(4)
                T[:3, :3] = self._keepout_R
                T[:3, 3] = (corners.min(axis=0) + corners.max(axis=0)) / 2.0
                geom = fcl.Box(cell * (b - a + 1), cell, cell * (bottom - top + 1))
                ob = Obstacle("row_keepout", "keepout", T[:3, 3].copy())
                self._keepout_boxes.append((geom, fcl.CollisionObject(geom, _tf(T)), ob))
                a = b + 1
        self._dirty = True

    @property
    def keepout_centers(self) -> np.ndarray:
        """(N, 3) the centres of the row keep-out's cells still in the world (base frame)."""
        return self._keepout_centers[self._keepout_in].copy()

    def clear_keepout(self, seen: np.ndarray) -> int:
        """Take out of the world the keep-out cells marked in ``seen`` ((N,) bool over ``keepout_centers``): space a
        camera has seen through. Returns how many cells were taken out."""
        idx = np.flatnonzero(self._keepout_in)
        seen = np.asarray(seen, bool).reshape(-1)
        if len(seen) != len(idx):
            raise ValueError(f"seen: expected {len(idx)} flags (one per keep-out cell), got {len(seen)}")
        if not seen.any():
            return 0
        self._keepout_in[idx[seen]] = False
        self._keepout_build()
        return int(seen.sum())

    def add_front_plane(self, point: np.ndarray, normal: np.ndarray, half_size: float = 2.0) -> None:
        """The thesis' green plane: a thin wall at ``point`` facing ``normal`` (towards the robot)."""
        n = np.asarray(normal, float) / np.linalg.norm(normal)
        x = np.cross([0.0, 0.0, 1.0], n) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(n, x), n])
        T[:3, 3] = np.asarray(point, float) - n * 0.005
        self._add_static(fcl.Box(2 * half_size, 2 * half_size, 0.01), T, "front_plane", "plane")

    def set_vine_points(self, points_base: np.ndarray, padding_m: np.ndarray | float | None = None) -> int:
        """Model the vine from a point cloud (base frame) as one sphere per occupied voxel, at the centroid of
        its points, of radius half a voxel plus the padding (``padding_m``: one per point, or one for all; the voxel's
        largest; None: ``vine_padding_m``); returns the sphere count. (The centroid lies on the organ's surface, and a
        sphere adds the same margin in every direction, where the corners of an axis-aligned box reach 1.7 times as
        far: that matters for a cut 1 cm from the cordon.)"""
        pts = np.asarray(points_base, float).reshape(-1, 3)
        pad = np.broadcast_to(np.asarray(self.cfg.vine_padding_m if padding_m is None else padding_m, float),
                              (len(pts),))
        ok = np.all(np.isfinite(pts), axis=1) & (np.linalg.norm(pts, axis=1) <= self.cfg.local_radius_m)
        pts, pad = pts[ok], pad[ok]
        v = self.cfg.voxel_m
        if len(pts):
            keys, inverse = np.unique(np.floor(pts / v).astype(np.int64), axis=0, return_inverse=True)
            inverse = inverse.reshape(-1)
            counts = np.bincount(inverse, minlength=len(keys)).astype(float)
            centers = np.column_stack([np.bincount(inverse, pts[:, k], len(keys)) for k in range(3)]) / counts[:, None]
            voxel_pad = np.zeros(len(keys))
            np.maximum.at(voxel_pad, inverse, pad)
        else:
            centers, voxel_pad = np.zeros((0, 3)), np.zeros(0)
        radii = v / 2.0 + voxel_pad
        self._vine_radii = radii
        self._vine_geoms = [fcl.Sphere(float(r)) for r in radii]
        self._vine_objs = [fcl.CollisionObject(g, fcl.Transform(c)) for g, c in zip(self._vine_geoms, centers, strict=True)]
        self._vine_centers = centers
        self._vine_tree = None
        self._vine_index = {id(g): i for i, g in enumerate(self._vine_geoms)}
        self._dirty = True
        return len(centers)

    def set_allowed(self, points: np.ndarray | list | None) -> None:
        """Let the jaws touch the vine near these points (the organs being cut); None forbids all contact."""
        self.allowed_points = np.zeros((0, 3)) if points is None else np.asarray(points, float).reshape(-1, 3).copy()

    def exempt_start(self, q_start: np.ndarray | None, radius_rad: float = 0.15) -> None:
        """Contacts the arm already has at ``q_start`` (a stale or noisy perceived scene around where it
        stands) are ignored within ``radius_rad`` (max joint distance) of it, so it can leave; so are the vine
        spheres the jaws were allowed to touch there (the organ they are on) and those lying against the jaws there
        (``anchor_tolerance_m``), while the blade centre is still within a jaw's length of where it started: jaws
        sliding off a cut touch what they touched at it farther from the blade centre. Every other contact still
        counts. None clears the exemption."""
        self._start_q, self._start_pairs = None, set()
        self._anchors.pop("start", None)
        if q_start is None:
            return
        q = self.robot.check_q(q_start, "q_start")
        self._start_q, self._start_pairs, self._start_radius = q.copy(), self._anchor(q, "start"), radius_rad

    @contextlib.contextmanager
    def allowance_kept(self) -> Iterator[None]:
        """Whatever the body changes of the jaw allowance and the start and end exemptions is undone on leaving
        it: a check made in the middle of a plan (another configuration's exemptions) leaves the plan's own."""
        saved = (self.allowed_points.copy(), self._start_q, set(self._start_pairs), self._start_radius,
                 dict(self._anchors))
        try:
            yield
        finally:
            (self.allowed_points, self._start_q, self._start_pairs, self._start_radius, self._anchors) = saved

    def exempt_end(self, q_end: np.ndarray | None) -> None:
        """The approach's counterpart of ``exempt_start``'s sliding: the vine spheres the jaws are allowed to touch at
        the cut configuration ``q_end``, and those lying against them there, may be touched on the way onto it, within
        0.15 rad of it and while the blade centre is within a jaw's length of where it ends. None clears it."""
        self._anchors.pop("end", None)
        if q_end is not None:
            self._anchor(self.robot.check_q(q_end, "q_end"), "end")

    def _anchor(self, q: np.ndarray, name: str) -> set[tuple[str, str]]:
        """Record the jaws' allowed spheres at q, and those against them, as the anchor ``name``; returns the contact
        categories at q. The jaws are on a cut when they touch an allowed sphere there, or when the blade centre lies
        within ``allowed_radius_m`` of an allowed point: after the cut the part it took off has left the scene, and the
        jaws may touch nothing there, but the wood lying against them is as close as before."""
        touched: set[int] = set()
        pairs = {_category(p) for p in self.contacts(q, allowed_out=touched)}
        tcp = self.robot.fk(q, SHEARS_TCP)[:3, 3].copy()
        near_allowed = bool(len(self.allowed_points)) and float(
            np.min(np.linalg.norm(self.allowed_points - tcp, axis=1))) <= self.cfg.allowed_radius_m
        on_cut = bool(touched) or near_allowed
        if on_cut:
            touched |= self._against_jaws(q, tcp)
            if touched:
                self._anchors[name] = (q.copy(), touched, tcp)
        return pairs

    def _against_jaws(self, q: np.ndarray, tcp: np.ndarray) -> set[int]:
        """The vine spheres within ``anchor_tolerance_m`` of a jaw at q, their centres within ``allowed_radius_m`` of
        the blade centre ``tcp``: wood lying against the jaws on a cut. A sphere a hair off the jaw where the arm stands
        (a plan's end is checked at a finite resolution, and the arm stops within its tolerance) is touched by the
        first millimetre of the way off."""
        tol = self.cfg.anchor_tolerance_m
        if tol <= 0.0 or not len(self._vine_centers):
            return set()
        near = np.flatnonzero(np.linalg.norm(self._vine_centers - tcp, axis=1) <= self.cfg.allowed_radius_m)
        if not len(near):
            return set()
        Ts = self.robot.body_transforms(q)
        out: set[int] = set()
        for i in self._jaw_idx:
            T, half = Ts[i], np.asarray(self._bodies[i].dims, float) / 2.0
            local = (self._vine_centers[near] - T[:3, 3]) @ T[:3, :3]
            gap = np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=1) - self._vine_radii[near]
            out |= {int(k) for k in near[gap <= tol]}
        return out

    def _rebuild(self) -> None:
        if not self._dirty:
            return
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        static = self._static + self._keepout_boxes
        objs = [o for _, o, _ in static] + self._vine_objs
        self._obstacle_of = {id(g): ob for g, _, ob in static}
        if objs:
            self._manager.registerObjects(objs)
        self._manager.setup()
        self._dirty = False

    # ------------------------------------------------------------------ queries
    def _place(self, q: np.ndarray) -> None:
        Ts = self.robot.body_transforms(q)
        for T, o in zip(Ts, self._arm_objs, strict=True):
            o.setRotation(T[:3, :3])
            o.setTranslation(T[:3, 3])
        self._centres = Ts[:, :3, 3]
        self._placed = Ts
        self._placed_tcp = None
        self._placed_q = q

    def _name(self, geom_id: int) -> str | None:
        if geom_id in self._vine_index:
            return f"vine:{self._vine_index[geom_id]}"
        ob = self._obstacle_of.get(geom_id)
        return ob.name if ob else None

    def contacts(self, q: np.ndarray, first_only: bool = False, allowed_out: set[int] | None = None) -> list[tuple[str, str]]:
        """(body, obstacle) pairs in contact at q, self-collisions included, allowed contacts excluded (their vine
        spheres' indices go to ``allowed_out`` when given)."""
        q = self.robot.check_q(q)
        sliding = self._sliding_off(q)
        self._rebuild()
        self.checks += 1
        self._place(q)
        self._arm_manager.update()
        self._moving_manager.update()
        out = self._world_contacts(first_only)
        if out and first_only:
            return out
        if self._jaw_contacts(q, sliding, out, first_only, allowed_out):
            return out
        self._self_contacts(out, first_only)
        return out

    def _world_contacts(self, first_only: bool) -> list[tuple[str, str]]:
        """(body, obstacle) contacts of the arm and tool bodies but the jaws with the world, as placed: any contact counts."""
        out: list[tuple[str, str]] = []
        # Arm and tool bodies (but the jaws) against the world: any contact counts.
        data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=1 if first_only else 50))
        self._moving_manager.collide(self._manager, data, fcl.defaultCollisionCallback)
        for c in data.result.contacts:
            a, b = id(c.o1), id(c.o2)
            i = self._arm_index.get(a, self._arm_index.get(b))
            name = self._name(b) or self._name(a)
            if i is not None and name:
                out.append((self._bodies[i].name, name))
        return out

    def _jaw_contacts(self, q: np.ndarray, sliding: set[int], out: list[tuple[str, str]], first_only: bool,
                      allowed_out: set[int] | None) -> bool:
        """Append the jaws' contacts at q but allowed and sliding-off ones to out; True when it stopped at the first."""
        # The jaws: vine spheres may be touched lightly while the blade centre is near a cut (the referee's rule, with
        # the planner's margins): a cut the shears have left is no longer theirs to touch.
        for i in self._jaw_idx:
            data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=400, enable_contact=True))
            self._manager.collide(self._arm_objs[i], data, fcl.defaultCollisionCallback)
            for c in data.result.contacts:
                gid = id(c.o2) if id(c.o2) not in self._arm_index else id(c.o1)
                if gid in self._vine_index:
                    k = self._vine_index[gid]
                    if self._touch_allowed(i, k):
                        if allowed_out is not None:
                            allowed_out.add(k)
                        continue
                    if k in sliding and self._depth(i, k) <= -self.cfg.touch_margin_m:
                        continue
                name = self._name(gid)
                if name:
                    out.append((self._bodies[i].name, name))
                    if first_only:
                        return True
        return False

    def _touch_allowed(self, jaw: int, sphere: int) -> bool:
        """Whether jaw ``jaw``'s contact with vine sphere ``sphere`` is a touch (``robot.shears.touch``, with the
        planner's margins), at the configuration ``contacts`` placed: the blade centre within ``touch_radius`` of a cut
        being engaged (an allowed point), the sphere's centre (a perceived surface point) no deeper in the jaw than the
        touch depth less ``touch_margin_m`` (strict: at least ``touch_margin_m`` outside it)."""
        if not len(self.allowed_points):
            return False
        if self._placed_tcp is None:
            self._placed_tcp = self.robot.fk(self._placed_q, SHEARS_TCP)[:3, 3]
        if float(np.min(np.linalg.norm(self.allowed_points - self._placed_tcp, axis=1))) > self._touch_radius:
            return False
        return self._depth(jaw, sphere) <= self._touch_depth

    def _depth(self, jaw: int, sphere: int) -> float:
        """How deep (m) vine sphere ``sphere``'s centre lies in jaw ``jaw`` as ``contacts`` placed it (negative: outside)."""
        half = np.asarray(self._bodies[jaw].dims, float) / 2.0
        return -box_signed_distance(self._vine_centers[sphere], self._placed[jaw], half)

    def _self_contacts(self, out: list[tuple[str, str]], first_only: bool) -> None:
        """Append the self-collisions as placed to out, only checked pairs whose bounding spheres meet (first_only: one)."""
        # Self-collision: only the pairs that are checked, and of those only the ones whose bounding spheres meet.
        gap = np.linalg.norm(self._centres[self._pair_i] - self._centres[self._pair_j], axis=1)
        for k in np.flatnonzero(gap <= self._pair_reach):
            i, j = self._self_pairs[k]
            if fcl.collide(self._arm_objs[i], self._arm_objs[j], self._req1, fcl.CollisionResult()):
                out.append((self._bodies[i].name, self._bodies[j].name))
                if first_only:
                    return

    def _sliding_off(self, q: np.ndarray) -> set[int]:
        """The vine spheres the jaws may touch at q because it lies on the way off or onto a cut: within 0.15 rad
        of an anchor and its blade centre within a jaw's length (at least ``allowed_radius_m``) of the anchor's
        (``exempt_start``, ``exempt_end``): wood against a jaw's face at the cut stays against it until the jaw
        has slid past it."""
        out: set[int] = set()
        tcp: np.ndarray | None = None
        for q_a, touched, tcp_a in self._anchors.values():
            if np.max(np.abs(q - q_a)) > self._anchor_radius:
                continue
            if tcp is None:
                tcp = self.robot.fk(q, SHEARS_TCP)[:3, 3]
            if np.linalg.norm(tcp - tcp_a) <= self._slide_reach:
                out |= touched
        return out

    # ------------------------------------------------------------------ the tool alone, before IK
    @functools.cached_property
    def _tool_layout(self) -> list[tuple[int, np.ndarray, float]]:
        """The bodies rigid with the blade centre (the shears and the camera): each one's index, its pose in the blade
        centre's frame (T_tcp_body) and the largest distance (m) of its points from the blade centre."""
        q0 = np.zeros(7)
        Ts = self.robot.body_transforms(q0)
        T_tcp_inv = np.linalg.inv(self.robot.fk(q0, SHEARS_TCP))
        out = []
        for i, b in enumerate(self._bodies):
            if _chain_index(b.frame) < len(ARM_LINKS):
                continue
            T = T_tcp_inv @ Ts[i]
            out.append((i, T, float(np.linalg.norm(T[:3, 3])) + b.bounding_radius))
        return out

    def tool_surely_collides(self, T_tcp: np.ndarray, position_slack_m: float, angle_slack_rad: float) -> bool:
        """Whether every configuration whose blade centre lies within ``position_slack_m`` and ``angle_slack_rad`` of
        the pose ``T_tcp`` (base_link) is in collision because of the tool alone, as ``is_valid`` would count it: the
        cut-pose search asks it before IK (an IK solution reaches its target within those tolerances), so a
        candidate whose shears are in the wood is dropped without solving for the arm. Conservative by
        construction: a body moved by at most s (its points' displacement bound: the position slack plus the angle
        slack times its reach from the blade centre) still holds the same body shrunk by s where it was, so the
        shrunk shears, the motor body and the camera colliding at ``T_tcp`` collide at any such configuration; a jaw
        collides for certain where a vine sphere's centre lies deeper in it than the touch depth plus s (and
        inside it). Contacts of a kind the start exemption may forgive (``exempt_start``) are not counted. False is
        no promise that the tool is free."""
        T_tcp = np.asarray(T_tcp, float)
        self._rebuild()
        near_tcp: np.ndarray | None = None  # the vine spheres a jaw can reach
        for i, T_local, reach in self._tool_layout:
            body = self._bodies[i]
            slack = position_slack_m + angle_slack_rad * reach + 1e-5
            T = T_tcp @ T_local
            if is_jaw(body.name):
                if (body.name, "vine") in self._start_pairs or not len(self._vine_centers):
                    continue
                half = np.asarray(body.dims, float) / 2.0
                if near_tcp is None:
                    if self._vine_tree is None:
                        self._vine_tree = cKDTree(self._vine_centers)
                    jaw_reach = max(r for j, _, r in self._tool_layout if is_jaw(self._bodies[j].name))
                    near_tcp = self._vine_centers[self._vine_tree.query_ball_point(T_tcp[:3, 3], jaw_reach)]
                if not len(near_tcp):
                    continue
                local = np.abs((near_tcp - T[:3, 3]) @ T[:3, :3]) - half
                depth = -np.max(local, axis=1)  # a centre's depth inside the box (negative: outside)
                if float(np.max(depth)) >= max(self._touch_depth, 0.0) + slack:
                    return True
                continue
            key = (i, round(slack, 7))
            if key not in self._shrunk_geoms:
                self._shrunk_geoms[key] = _shrunk(body, slack)
            geom = self._shrunk_geoms[key]
            if geom is None:
                continue
            obj = fcl.CollisionObject(geom, _tf(T))
            data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=50 if self._start_pairs else 1))
            self._manager.collide(obj, data, fcl.defaultCollisionCallback)
            for c in data.result.contacts:
                gid = id(c.o2) if id(c.o1) == id(geom) else id(c.o1)
                name = self._name(gid)
                if name and _category((body.name, name)) not in self._start_pairs:
                    return True
        return False

    def in_collision(self, q: np.ndarray) -> bool:
        if self._start_pairs and np.max(np.abs(np.asarray(q, float) - self._start_q)) <= self._start_radius:
            return bool({_category(p) for p in self.contacts(q)} - self._start_pairs)
        return bool(self.contacts(q, first_only=True))

    def is_valid(self, q: np.ndarray) -> bool:
        """Within joint limits and collision-free."""
        return self.robot.within_limits(q) and not self.in_collision(q)

    def clearance(self, q: np.ndarray) -> float:
        """Smallest distance (m) from any arm or tool body (jaws excepted) to the world; <= 0 in contact."""
        q = self.robot.check_q(q)
        self._rebuild()
        self._place(q)
        best = np.inf
        for i in self._other_idx:
            data = fcl.DistanceData(request=fcl.DistanceRequest())
            self._manager.distance(self._arm_objs[i], data, fcl.defaultDistanceCallback)
            best = min(best, float(data.result.min_distance))
        return best

    def segment_valid(self, qa: np.ndarray, qb: np.ndarray, resolution: float) -> bool:
        """Joint-space straight segment collision-free at the given resolution (bisection order)."""
        return self.segment_conflict(qa, qb, resolution) is None

    def segment_conflict(self, qa: np.ndarray, qb: np.ndarray, resolution: float) -> str | None:
        """None when the joint-space straight segment is valid at the given resolution (checked in bisection
        order); else what is wrong at the first invalid configuration found ("joint limits" or "body touches
        obstacle")."""
        n = max(1, int(np.ceil(np.max(np.abs(qb - qa)) / resolution)))
        for k in _bisection_order(n):
            q = qa + (qb - qa) * (k / n)
            if not self.is_valid(q):
                if not self.robot.within_limits(q):
                    return "joint limits"
                c = self.contacts(q)
                if self._start_pairs and np.max(np.abs(q - self._start_q)) <= self._start_radius:
                    c = [p for p in c if _category(p) not in self._start_pairs]  # what is_valid counted
                c = c or [("?", "?")]
                return f"{c[0][0]} touches {c[0][1]}"
        return None

    @property
    def vine_sphere_count(self) -> int:
        return len(self._vine_objs)

    @property
    def vine_centers(self) -> np.ndarray:
        """(N, 3) the vine spheres' centres (base_link), sphere ``i`` of the obstacle names ``vine:i``; a read-only view."""
        view = self._vine_centers.view()
        view.flags.writeable = False
        return view

    @property
    def vine_radii(self) -> np.ndarray:
        """The vine spheres' radii (m), one per sphere (``vine_centers``): half a voxel plus the padding."""
        return self._vine_radii.copy()

    @property
    def anchors(self) -> tuple[str, ...]:
        """The names of the anchors the jaws slide on or off a cut from, sorted: ``"start"`` (``exempt_start``),
        ``"end"`` (``exempt_end``), where set."""
        return tuple(sorted(self._anchors))

    def sliding_off(self, q: np.ndarray) -> set[int]:
        """The indices of the vine spheres the jaws may touch at q because it lies on the way off or onto a cut (the
        exemption ``contacts`` makes for the anchors); a new set."""
        return self._sliding_off(np.asarray(q, float))


def box_signed_distance(p: np.ndarray, T_box: np.ndarray, half: np.ndarray) -> float:
    """Signed distance (m) from the point p to the box of half sizes ``half`` at pose ``T_box``: positive outside,
    minus the depth inside."""
    local = np.abs((np.asarray(p, float) - T_box[:3, 3]) @ T_box[:3, :3]) - half
    outside = float(np.linalg.norm(np.maximum(local, 0.0)))
    return outside if outside > 0.0 else float(np.max(local))


def _shrunk(body: CollisionBody, slack: float) -> fcl.CollisionGeometry | None:
    """The body's primitive shrunk by ``slack`` (m) on every side, or None when nothing would be left of it: the
    shrunk body grown by ``slack`` in every direction fits inside the body."""
    d = body.dims
    if body.shape == "capsule":
        return fcl.Capsule(d[0] - slack, d[1]) if d[0] > slack else None
    if body.shape == "cylinder":
        return fcl.Cylinder(d[0] - slack, d[1] - 2 * slack) if d[0] > slack and d[1] > 2 * slack else None
    if min(d) <= 2 * slack:
        return None
    return fcl.Box(*(v - 2 * slack for v in d))


def _category(pair: tuple[str, str]) -> tuple[str, str]:
    """(body, obstacle kind): the vine's voxels count as one obstacle, "vine"."""
    body, obstacle = pair
    return body, obstacle.split(":")[0]


def _bisection_order(n: int) -> list[int]:
    """Indices 1..n in an order that samples the middle first (collisions are found sooner)."""
    out: list[int] = [n]
    seen = {0, n}
    step = n
    while step > 1:
        half = step // 2 if step % 2 == 0 else (step + 1) // 2
        for start in range(0, n, step):
            k = start + half
            if k < n and k not in seen:
                out.append(k)
                seen.add(k)
        step = half
    out.extend(k for k in range(1, n) if k not in seen)
    return out
