"""The simulated world the fakes share: the vine, the trellis, the ground, where the robot stands.

It referees what the kinematic fake does: collisions of the arm with the vine, the trellis, the
platform or the ground (python-fcl), and what the shears cut when they close.

Collision observers (for diagnosis: ``bench.diagnostics.collisions``): ``SimWorld.add_collision_observer(observer)``
registers, on one world, a callable that ``check_collisions`` calls whenever it records new contacts, as
``observer(world, q, stamp, motion_id, events)``: the world, the check's arguments and the ``CollisionEvent`` list
it records and returns (never empty). ``remove_collision_observer`` takes it out; ``observing_collisions`` does both
round a ``with`` block. Observers run in registration order before the events reach the caller and must not change
them; with none registered a check costs one check of an empty list more.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import fcl
import numpy as np
from scipy.spatial import cKDTree

from core.frames import SHEARS_TCP
from core.observers import Observers
from planning.robot_model import RobotModel, fcl_geometry, rpy_to_matrix
from sim_hw.config import BaseConfig
from sim_hw.geometry import closest_on_polyline, tangent_at, tube_surface_points, value_at
from sim_hw.meshes import organ_sides, tube
from sim_hw.vine import Vine

# Bodies allowed to touch a given obstacle class: the blades touch the organ they cut; the base sits on
# the platform.
ALLOWED_CONTACTS = {("base_link_capsule", "platform"), ("shoulder_link_capsule", "platform")}
JAWS = ("shears_jaw_a", "shears_jaw_b")
JAW_ALLOWANCE_M = 0.03  # the jaws may touch the vine this close to the blade centre (the organ being cut)
JAW_SURFACE_SPACING_M = 0.001  # how finely an organ's surface is sampled to find wood inside a jaw past the allowance


@dataclass
class CollisionEvent:
    stamp: float
    body: str
    obstacle: str  # "organ:<id>:<class>", "wire", "post", "ground", "platform"

    def to_json(self) -> dict:
        return {"stamp": round(self.stamp, 4), "body": self.body, "obstacle": self.obstacle}


@dataclass
class CutEvent:
    """What one close of the shears did. ``outcome``: cut, nothing, wire, too_thick, glance, jam."""

    stamp: float
    outcome: str
    tcp_world: np.ndarray
    organ: int | None = None
    organ_class: str | None = None
    s: float | None = None
    diameter_mm: float | None = None
    distance_m: float | None = None
    removed: list[int] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "stamp": round(self.stamp, 4),
            "outcome": self.outcome,
            "tcp_world": [round(float(v), 5) for v in self.tcp_world],
            "organ": self.organ,
            "organ_class": self.organ_class,
            "s_m": None if self.s is None else round(self.s, 5),
            "diameter_mm": None if self.diameter_mm is None else round(self.diameter_mm, 3),
            "distance_m": None if self.distance_m is None else round(self.distance_m, 5),
            "removed": self.removed,
        }


# observer(world, q, stamp, motion_id, the new events); see the module docstring
CollisionObserver = Callable[["SimWorld", np.ndarray, float, int, list[CollisionEvent]], None]


def base_transform(cfg: BaseConfig) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix((0.0, 0.0, np.radians(cfg.yaw_deg)))
    T[:3, 3] = cfg.xyz_m
    return T


def platform_box(T_world_base: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float]]:
    """The platform the arm stands on: (T_world_box, size). Its top is 1 cm under base_link, it reaches
    0.2 m in front of the base and 0.5 m behind it, 0.6 m wide, down to the ground."""
    height = max(float(T_world_base[2, 3]) - 0.01, 0.01)
    T = T_world_base.copy()
    T[:3, 3] = T_world_base[:3, 3] - T_world_base[:3, :3] @ np.array([0.15, 0.0, 0.0])
    T[2, 3] = height / 2
    return T, (0.7, 0.6, height)


def _fcl_tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(T[:3, :3], T[:3, 3])


class SimWorld:
    def __init__(self, vine: Vine, robot: RobotModel, base: BaseConfig | None = None,
                 cut_tolerance_m: float = 0.008, max_cut_diameter_mm: float = 25.0,
                 straddle_max_deg: float = 60.0) -> None:
        self.vine = vine
        self.robot = robot
        self.T_world_base = base_transform(base or BaseConfig())
        self.cut_tolerance_m = cut_tolerance_m
        self.max_cut_diameter_mm = max_cut_diameter_mm
        self.straddle_max_deg = straddle_max_deg
        self.cuts: list[CutEvent] = []
        self.collisions: list[CollisionEvent] = []
        self._contact_keys: set[tuple[str, str]] = set()
        self._vine_version: int | None = None
        self._obstacles = fcl.DynamicAABBTreeCollisionManager()
        self._names: dict[int, str] = {}
        self._geoms: list[fcl.CollisionGeometry] = []
        self._objs: list[fcl.CollisionObject] = []
        self._arm_objs: list[tuple[str, fcl.CollisionObject]] = []
        self._arm_names: dict[int, str] = {}
        self._arm_geoms: list[fcl.CollisionGeometry] = []  # kept alive: contacts refer to them by id
        for body in robot.collision_bodies:
            geom = fcl_geometry(body)
            obj = fcl.CollisionObject(geom, fcl.Transform())
            self._arm_objs.append((body.name, obj))
            self._arm_names[id(geom)] = body.name
            self._arm_geoms.append(geom)
        self._arm_manager = fcl.DynamicAABBTreeCollisionManager()
        self._arm_manager.registerObjects([o for _, o in self._arm_objs])
        self._arm_manager.setup()
        self._jaw_half = {b.name: np.asarray(b.dims, float) / 2.0 for b in robot.collision_bodies if b.name in JAWS}
        self._surfaces: dict[int, tuple[cKDTree, np.ndarray]] = {}  # organ id: its sampled surface (this vine version)
        # ``observer(world, q, stamp, motion_id, events)`` whenever ``check_collisions`` records new contacts
        self._collision_observers: Observers[CollisionObserver] = Observers()
        self.add_collision_observer = self._collision_observers.add
        self.remove_collision_observer = self._collision_observers.remove
        self.observing_collisions = self._collision_observers.observing

    # ------------------------------------------------------------------ frames
    def T_world(self, q: np.ndarray, frame: str) -> np.ndarray:
        return self.T_world_base @ self.robot.fk(q, frame)

    # ------------------------------------------------------------------ obstacles
    def _rebuild_obstacles(self) -> None:
        if self._vine_version == self.vine.version:
            return
        self._surfaces = {}
        objs: list[fcl.CollisionObject] = []
        names: dict[int, str] = {}
        geoms: list[fcl.CollisionGeometry] = []

        def add(geom: fcl.CollisionGeometry, T: np.ndarray, name: str) -> None:
            obj = fcl.CollisionObject(geom, _fcl_tf(T))
            objs.append(obj)
            geoms.append(geom)
            names[id(geom)] = name

        for o in self.vine.organs.values():
            if o.kind == "node":
                continue  # nodes are swellings of their cane; the cane's geometry covers them
            v, t, _ = tube(o.points, o.radii, organ_sides(o))
            m = fcl.BVHModel()
            m.beginModel(len(v), len(t))
            m.addSubModel(v, t.astype(np.int64))
            m.endModel()
            add(m, np.eye(4), f"organ:{o.id}:{o.kind}")
        s = self.vine.structures
        wire_len = s.wire_x[1] - s.wire_x[0]
        Tw = np.eye(4)
        Tw[:3, :3] = rpy_to_matrix((0.0, np.pi / 2, 0.0))
        Tw[:3, 3] = [(s.wire_x[0] + s.wire_x[1]) / 2, 0.0, s.wire_height]
        add(fcl.Capsule(s.wire_radius, wire_len), Tw, "wire")
        for x in s.post_x:
            Tp = np.eye(4)
            Tp[:3, 3] = [x, 0.0, s.post_height / 2]
            add(fcl.Box(s.post_size, s.post_size, s.post_height), Tp, "post")
        Tg = np.eye(4)
        Tg[2, 3] = -0.05
        add(fcl.Box(20.0, 20.0, 0.1), Tg, "ground")
        Tpl, size = platform_box(self.T_world_base)
        add(fcl.Box(*size), Tpl, "platform")
        self._obstacles = fcl.DynamicAABBTreeCollisionManager()
        self._obstacles.registerObjects(objs)
        self._obstacles.setup()
        self._geoms = geoms
        self._objs = objs
        self._names = names
        self._vine_version = self.vine.version

    def contacts(self, q: np.ndarray) -> list[tuple[str, str]]:
        """(body, obstacle) pairs in contact at q, without the allowed ones."""
        self._rebuild_obstacles()
        jaw_pose: dict[str, np.ndarray] = {}
        for (body_, pose), (_, obj) in zip(self.robot.body_poses(q), self._arm_objs, strict=True):
            obj.setTransform(_fcl_tf(self.T_world_base @ pose))
            if body_.name in self._jaw_half:
                jaw_pose[body_.name] = self.T_world_base @ pose
        self._arm_manager.update()
        tcp = self.T_world(q, SHEARS_TCP)[:3, 3]
        req = fcl.CollisionRequest(num_max_contacts=200, enable_contact=True)
        cdata = fcl.CollisionData(request=req)
        self._arm_manager.collide(self._obstacles, cdata, fcl.defaultCollisionCallback)
        out: set[tuple[str, str]] = set()
        for c in cdata.result.contacts:
            a, b = id(c.o1), id(c.o2)
            body = self._arm_names.get(a) or self._arm_names.get(b)
            obstacle = self._names.get(b) or self._names.get(a)
            if body is None or obstacle is None:
                continue
            category = "vine" if obstacle.startswith("organ:") else obstacle
            if (body, category) in ALLOWED_CONTACTS:
                continue
            if (body in JAWS and category == "vine" and np.linalg.norm(np.asarray(c.pos) - tcp) <= JAW_ALLOWANCE_M
                    and not self._jaw_in_wood_beyond(body, jaw_pose[body], int(obstacle.split(":")[1]), tcp)):
                continue
            out.add((body, obstacle))
        return sorted(out)

    def _jaw_in_wood_beyond(self, body: str, T_world_jaw: np.ndarray, organ_id: int, tcp: np.ndarray) -> bool:
        """Whether the organ's surface (sampled every ``JAW_SURFACE_SPACING_M``) lies inside the jaw farther than
        ``JAW_ALLOWANCE_M`` from the blade centre. fcl reports a few contact points per mesh triangle; a jaw lying
        along an organ can have them all near the blade centre while it is in the wood farther up."""
        if organ_id not in self._surfaces:
            o = self.vine.organs[organ_id]
            pts = tube_surface_points(o.points, o.radii, JAW_SURFACE_SPACING_M)
            self._surfaces[organ_id] = (cKDTree(pts), pts)
        tree, pts = self._surfaces[organ_id]
        half = self._jaw_half[body]
        idx = tree.query_ball_point(T_world_jaw[:3, 3], float(np.linalg.norm(half)))
        if not idx:
            return False
        cand = pts[idx]
        local = (cand - T_world_jaw[:3, 3]) @ T_world_jaw[:3, :3]
        inside = np.all(np.abs(local) <= half, axis=1)
        return bool(np.any(np.linalg.norm(cand[inside] - tcp, axis=1) > JAW_ALLOWANCE_M))

    def check_collisions(self, q: np.ndarray, stamp: float, motion_id: int) -> list[CollisionEvent]:
        """Record new contacts (once per motion, body and obstacle), show them to the collision observers (module
        docstring) and return them."""
        new: list[CollisionEvent] = []
        for body, obstacle in self.contacts(q):
            key = (f"{motion_id}:{body}", obstacle)
            if key in self._contact_keys:
                continue
            self._contact_keys.add(key)
            ev = CollisionEvent(stamp, body, obstacle)
            self.collisions.append(ev)
            new.append(ev)
        if new and self._collision_observers:
            self._collision_observers.notify(self, q, stamp, motion_id, list(new))
        return new

    def near_vine(self, q: np.ndarray, within_m: float = 0.02) -> bool:
        """Whether the blade centre at q is within ``within_m`` of an organ's surface (a motion to a cut)."""
        p = self.T_world(q, SHEARS_TCP)[:3, 3]
        for o in self.vine.organs.values():
            if o.kind == "node":
                continue
            s, d, _ = closest_on_polyline(o.points, p)
            if d - value_at(o.points, o.radii, s) <= within_m:
                return True
        return False

    # ------------------------------------------------------------------ cutting
    def close_shears(self, q: np.ndarray, stamp: float) -> CutEvent:
        """Evaluate a close of the blades at q, cut the vine if an organ is between them, record it."""
        T_tcp = self.T_world(q, SHEARS_TCP)
        p = T_tcp[:3, 3]
        blade_normal = T_tcp[:3, 1]  # the organ must cross the blades' plane (tcp x-z)
        best: tuple[float, int, float, float] | None = None  # surface distance, organ id, s, radius
        for o in self.vine.organs.values():
            if o.kind == "node":
                continue
            s, d, _ = closest_on_polyline(o.points, p)
            r = value_at(o.points, o.radii, s)
            surf = d - r
            if best is None or surf < best[0]:
                best = (surf, o.id, s, r)
        st = self.vine.structures
        wire_d = float(np.hypot(p[1], p[2] - st.wire_height)) - st.wire_radius
        in_wire_span = st.wire_x[0] <= p[0] <= st.wire_x[1]
        tol = self.cut_tolerance_m
        if in_wire_span and wire_d <= tol and (best is None or wire_d <= best[0]):
            ev = CutEvent(stamp, "wire", p.copy(), distance_m=wire_d)
        elif best is None or best[0] > tol:
            ev = CutEvent(stamp, "nothing", p.copy(), distance_m=None if best is None else best[0])
        else:
            surf, oid, s, r = best
            organ = self.vine.organs[oid]
            diameter_mm = 2000.0 * r
            axis = tangent_at(organ.points, s)
            cross = np.degrees(np.arccos(np.clip(abs(float(axis @ blade_normal)), 0.0, 1.0)))
            if diameter_mm > self.max_cut_diameter_mm:
                ev = CutEvent(stamp, "too_thick", p.copy(), oid, organ.kind, s, diameter_mm, surf)
            elif cross > self.straddle_max_deg:
                ev = CutEvent(stamp, "glance", p.copy(), oid, organ.kind, s, diameter_mm, surf)
            else:
                rec = self.vine.cut(oid, s)
                ev = CutEvent(stamp, "cut", p.copy(), oid, organ.kind, s, diameter_mm, surf, rec.removed)
        self.cuts.append(ev)
        return ev
