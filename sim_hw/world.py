"""The simulated world the fakes share: the vine, the trellis, the ground, where the robot stands.

It referees what the kinematic fake does: collisions of the arm with the vine, the trellis, the
platform or the ground (python-fcl), the jaws' touches on wood by the shears' touch rule (``robot.shears.touch``,
shears.md section 2: the overlap measured in the true organ's solid, ``OrganSolid``, the blade centre's distance to
where the blades close, its speed), and what the shears cut when they close. It judges the executed motion: it knows
nothing of plans.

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
from planning.config import TouchConfig
from planning.robot_model import RobotModel, fcl_geometry, rpy_to_matrix
from planning.shears_model import is_jaw
from sim_hw.config import BaseConfig
from sim_hw.geometry import arc_lengths, closest_on_polyline, tangent_at, value_at
from sim_hw.meshes import organ_sides, tube
from sim_hw.plausibility import BASE_LINK_CLEARANCE_M, FOLD_CLEARANCE_M, PLATFORM_TOLERANCE_M
from sim_hw.vine import Vine, VineError

# Bodies allowed to touch a given obstacle class: the base sits on the platform.
ALLOWED_CONTACTS = {("base_link_capsule", "platform"), ("shoulder_link_capsule", "platform")}
AXIS_SPACING_M = 0.001  # how finely an organ's axis is sampled to measure how deep a jaw lies in it


class OrganSolid:
    """An organ's wood as the renderer's mesh draws it, to measure how deep a box (a jaw) lies in it: a tube along the
    organ's polyline, its radius interpolated, with flat ends (a spur's tip, a cut's face).

    Inside, spheres of the local radius centred on the axis sampled every ``AXIS_SPACING_M`` sweep the tube, bends
    included; they stop where a sphere would reach past an end. From there to the end, a cylinder of the end's largest
    radius (fcl's primitive) stands for the wood: a sphere at the end would reach one radius beyond the flat face into
    air and count a jaw beside a spur's tip as pressed into its wood. An organ shorter than its diameter (a cut's stub)
    is two cylinders, from either end to its middle. The depth is the deepest of the spheres' (the
    radius less the sample's signed distance to the box) and the end cylinders' (fcl's penetration depth)."""

    def __init__(self, points: np.ndarray, radii: np.ndarray) -> None:
        cum = arc_lengths(points)
        length = float(cum[-1])
        ss = np.arange(0.0, length + AXIS_SPACING_M, AXIS_SPACING_M).clip(max=length)
        rr = np.interp(ss, cum, radii)
        inner = (ss - rr >= 0.0) & (ss + rr <= length)  # spheres that stay between the end faces
        if inner.any():
            a_end, b_end = float(ss[np.argmax(inner)]), float(ss[len(ss) - 1 - np.argmax(inner[::-1])])
        else:  # shorter than its diameter (a stub): two cylinders, from either end to the middle, are all of it
            a_end = b_end = length / 2.0
        self.axis = np.column_stack([np.interp(ss[inner], cum, points[:, k]) for k in range(3)])
        self.radii = rr[inner]
        self.tree = cKDTree(self.axis) if inner.any() else None
        self.reach = float(self.radii.max()) if inner.any() else 0.0
        # (the cylinder, its centre, the distance from the centre within which a box's centre must lie to reach it)
        self.ends: list[tuple[fcl.CollisionObject, np.ndarray, float]] = []
        for a, b in ((a_end, 0.0), (b_end, length)):
            if abs(b - a) < 1e-6:
                continue
            pa, pb = (np.array([np.interp(v, cum, points[:, k]) for k in range(3)]) for v in (a, b))
            r = float(np.interp(np.linspace(min(a, b), max(a, b), 5), cum, radii).max())
            h = float(np.linalg.norm(pb - pa))
            T = np.eye(4)
            T[:3, :3] = _z_to(pb - pa)
            T[:3, 3] = (pa + pb) / 2.0
            self.ends.append((fcl.CollisionObject(fcl.Cylinder(r, h), _fcl_tf(T)), T[:3, 3], float(np.hypot(r, h / 2))))

    def depth_in_box(self, T_world_box: np.ndarray, half: np.ndarray) -> float:
        """How deep (m) the wood lies in the box of half-extents ``half`` at ``T_world_box``: 0 when apart."""
        centre, R = T_world_box[:3, 3], T_world_box[:3, :3]
        size = float(np.linalg.norm(half))
        best = 0.0
        idx = self.tree.query_ball_point(centre, size + self.reach) if self.tree is not None else []
        if idx:
            local = np.abs((self.axis[idx] - centre) @ R) - half
            outside = np.linalg.norm(np.maximum(local, 0.0), axis=1)
            signed = np.where(outside > 0.0, outside, np.max(local, axis=1))
            best = max(best, float(np.max(self.radii[idx] - signed)))
        near = [obj for obj, c, reach in self.ends if np.linalg.norm(c - centre) <= size + reach]
        if near:
            box = fcl.CollisionObject(fcl.Box(*(2.0 * half)), _fcl_tf(T_world_box))
            for obj in near:
                res = fcl.CollisionResult()
                if fcl.collide(box, obj, fcl.CollisionRequest(enable_contact=True), res):
                    best = max(best, max(float(c.penetration_depth) for c in res.contacts))
        return best


def _z_to(d: np.ndarray) -> np.ndarray:
    """A rotation taking z onto the direction d (fcl's cylinder lies along its z)."""
    z = d / np.linalg.norm(d)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


@dataclass
class CollisionEvent:
    """A contact the touch rule does not allow. ``depth_m``: a jaw's overlap with the wood, for a jaw on wood (None for
    any other body or obstacle); ``why``: for a jaw on wood, which part of the rule it broke (``deeper``, ``too fast``,
    ``away from a cut``, ``strict``)."""

    stamp: float
    body: str
    obstacle: str  # "organ:<id>:<class>", "wire", "post", "ground", "platform"
    depth_m: float | None = None
    why: str | None = None

    def to_json(self) -> dict:
        out: dict = {"stamp": round(self.stamp, 4), "body": self.body, "obstacle": self.obstacle}
        if self.depth_m is not None:
            out["depth_mm"] = round(1000.0 * self.depth_m, 3)
        if self.why is not None:
            out["why"] = self.why
        return out


@dataclass
class TouchEvent:
    """A jaw's light contact with wood near a cut (shears.md section 2), once per cut, body and organ, with its
    deepest overlap. ``cut``: the index in ``SimWorld.cuts`` of the close it belongs to."""

    cut: int
    stamp: float
    body: str
    obstacle: str
    depth_m: float

    def to_json(self) -> dict:
        return {"cut": self.cut, "stamp": round(self.stamp, 4), "body": self.body, "obstacle": self.obstacle,
                "depth_mm": round(1000.0 * self.depth_m, 3)}


@dataclass
class _Pending:
    """A jaw's light, slow contact with wood not yet near a close: it is a touch of the next close if every sample of
    it lies within the engage radius of that close, else a collision."""

    stamp: float
    q: np.ndarray  # where it began (for the collision observers, should it become a collision)
    tcp: list[np.ndarray]
    depth_m: float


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


def check_clear_of_base(vine: Vine, T_world_base: np.ndarray) -> None:
    """VineError naming the organ unless the vine stands clear of the robot's base: its surface
    ``BASE_LINK_CLEARANCE_M`` from base_link's origin, its axis no deeper than ``PLATFORM_TOLERANCE_M`` into the
    platform (``platform_box``)."""
    T_box, size = platform_box(T_world_base)
    half = np.asarray(size) / 2.0 - PLATFORM_TOLERANCE_M
    base = T_world_base[:3, 3]
    for oid, o in sorted(vine.organs.items()):
        gap = np.linalg.norm(o.points - base, axis=1) - o.radii
        if gap.min() < BASE_LINK_CLEARANCE_M:
            raise VineError(f"organ {oid} ({o.kind}).points: passes {1000 * max(gap.min(), 0.0):.0f} mm from the "
                            f"robot's base (base_link at {np.round(base, 3).tolist()} m), closer than "
                            f"{1000 * BASE_LINK_CLEARANCE_M:.0f} mm")
        local = (o.points - T_box[:3, 3]) @ T_box[:3, :3]
        inside = np.all(np.abs(local) < half, axis=1)
        if inside.any():
            p = o.points[int(np.argmax(inside))]
            raise VineError(f"organ {oid} ({o.kind}).points: {np.round(p, 3).tolist()} m is inside the platform the "
                            f"robot stands on (more than {1000 * PLATFORM_TOLERANCE_M:.0f} mm in)")


def check_clear_of_arm(world: SimWorld, q: np.ndarray) -> None:
    """VineError naming the organ and the body unless the arm at ``q`` (where it starts: folded) stands
    ``FOLD_CLEARANCE_M`` or more from every organ: a vine grown through the folded robot, or against it, is a robot
    placed into the vine, and its first move, planned before any camera has seen the vine, would break canes."""
    gap, body, obstacle = world.wood_clearance(q)
    if obstacle is not None and gap < FOLD_CLEARANCE_M:
        oid = int(obstacle.split(":")[1])
        where = "passes through the arm" if gap <= 0.0 else f"passes {1000 * gap:.0f} mm from the arm"
        raise VineError(f"organ {oid} ({world.vine.organs[oid].kind}).points: {where} where it starts (folded: {body}), "
                        f"closer than {1000 * FOLD_CLEARANCE_M:.0f} mm; the robot would stand inside the vine")


def _fcl_tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(T[:3, :3], T[:3, 3])


class SimWorld:
    def __init__(self, vine: Vine, robot: RobotModel, base: BaseConfig | None = None,
                 cut_tolerance_m: float = 0.008, max_cut_diameter_mm: float = 25.0,
                 straddle_max_deg: float = 60.0, touch: TouchConfig | None = None) -> None:
        self.vine = vine
        self.touch = touch or TouchConfig()
        self.touches: list[TouchEvent] = []
        self._pending: dict[tuple[int, str, str], _Pending] = {}
        self._last_close: np.ndarray | None = None  # the blade centre at the last close (the cut being left)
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
        self._jaw_half = {b.name: np.asarray(b.dims, float) / 2.0 for b in robot.collision_bodies if is_jaw(b.name)}
        # organ id: its solid, to measure how deep a jaw lies in it (built on first contact, dropped when the vine changes)
        self._solids: dict[int, OrganSolid] = {}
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
        self._solids = {}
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

    def _place_arm(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Put the arm's collision objects where they are at q; their world poses by body name."""
        placed: dict[str, np.ndarray] = {}
        for (body, pose), (_, obj) in zip(self.robot.body_poses(q), self._arm_objs, strict=True):
            T = self.T_world_base @ pose
            obj.setTransform(_fcl_tf(T))
            placed[body.name] = T
        return placed

    def _classify(self, q: np.ndarray) -> tuple[list[tuple[str, str]], dict[tuple[str, str], float]]:
        """The contacts at q: (body, obstacle) pairs that are collisions wherever the arm is, and the jaws' contacts with
        wood that may be touches, with their depth (m), deepest per pair."""
        self._rebuild_obstacles()
        placed = self._place_arm(q)
        jaw_pose = {name: T for name, T in placed.items() if name in self._jaw_half}
        self._arm_manager.update()
        req = fcl.CollisionRequest(num_max_contacts=200, enable_contact=True)
        cdata = fcl.CollisionData(request=req)
        self._arm_manager.collide(self._obstacles, cdata, fcl.defaultCollisionCallback)
        hard: set[tuple[str, str]] = set()
        soft: dict[tuple[str, str], float] = {}
        for c in cdata.result.contacts:
            a, b = id(c.o1), id(c.o2)
            body = self._arm_names.get(a) or self._arm_names.get(b)
            obstacle = self._names.get(b) or self._names.get(a)
            if body is None or obstacle is None:
                continue
            category = "vine" if obstacle.startswith("organ:") else obstacle
            if (body, category) in ALLOWED_CONTACTS:
                continue
            if body in jaw_pose and category == "vine":
                if (body, obstacle) not in soft:
                    soft[(body, obstacle)] = self._jaw_depth(body, jaw_pose[body], int(obstacle.split(":")[1]))
                continue
            hard.add((body, obstacle))
        return sorted(hard), soft

    def wood_clearance(self, q: np.ndarray) -> tuple[float, str | None, str | None]:
        """The smallest distance (m; 0 in contact) from any arm or tool body at q to any organ, with the body and the
        organ (``organ:ID:kind``); (inf, None, None) for a vine without organs."""
        self._rebuild_obstacles()
        self._place_arm(q)
        best: tuple[float, str | None, str | None] = (np.inf, None, None)
        for geom, obj in zip(self._geoms, self._objs, strict=True):
            organ = self._names[id(geom)]
            if not organ.startswith("organ:"):
                continue
            for name, arm in self._arm_objs:
                d = max(float(fcl.distance(arm, obj, fcl.DistanceRequest(), fcl.DistanceResult())), 0.0)
                if d < best[0]:
                    best = (d, name, organ)
        return best

    def contacts(self, q: np.ndarray) -> list[tuple[str, str]]:
        """(body, obstacle) pairs in contact at q that no engagement allows: every contact but the base on the platform
        and a jaw on wood no deeper than the touch depth (``robot.shears.touch.max_depth_m``; strict: none)."""
        hard, soft = self._classify(q)
        return sorted(hard + [pair for pair, depth in soft.items() if self.touch.strict or depth > self.touch.max_depth_m])

    def _jaw_depth(self, body: str, T_world_jaw: np.ndarray, organ_id: int) -> float:
        """How deep (m) the organ's wood lies in the jaw box: the organ as the mesh draws it, a tube with flat ends
        (``OrganSolid``), its penetration into the box (0 when the tube only grazes it: fcl's mesh is the tube's
        polygon)."""
        solid = self._solids.get(organ_id)
        if solid is None:
            solid = self._solids[organ_id] = OrganSolid(self.vine.organs[organ_id].points,
                                                      self.vine.organs[organ_id].radii)
        return solid.depth_in_box(T_world_jaw, self._jaw_half[body])

    def _tcp_speed(self, q: np.ndarray, qd: np.ndarray | None) -> float:
        if qd is None:
            return 0.0
        return float(np.linalg.norm(self.robot.jacobian(q)[:3] @ np.asarray(qd, float)))

    def check_collisions(self, q: np.ndarray, stamp: float, motion_id: int,
                         qd: np.ndarray | None = None) -> list[CollisionEvent]:
        """Judge the contacts at q (the arm moving at ``qd``) by the touch rule, record the new collisions (once per
        motion, body and obstacle), show them to the collision observers (module docstring) and return them. A jaw on
        wood, no deeper than the touch depth and the blade centre no faster than the engagement speed, is a touch of the
        cut just made while the blade centre has not left the engage radius of it since, else it waits for the next close
        (``close_shears``), which makes it a touch or a collision; ``settle`` makes those left collisions."""
        hard, soft = self._classify(q)
        t = self.touch
        tcp = self.T_world(q, SHEARS_TCP)[:3, 3]
        if self._last_close is not None and np.linalg.norm(tcp - self._last_close) > t.engage_radius_m:
            self._last_close = None  # the way off the cut ends where the blade centre leaves its engage radius
        speed = self._tcp_speed(q, qd) if soft else 0.0
        found: list[CollisionEvent] = [CollisionEvent(stamp, body, obstacle) for body, obstacle in hard]
        for (body, obstacle), depth in sorted(soft.items()):
            why = ("strict" if t.strict else "deeper" if depth > t.max_depth_m
                   else "too fast" if speed > t.engage_speed_m_s else None)
            if why is not None:
                found.append(CollisionEvent(stamp, body, obstacle, depth, why))
            elif self._last_close is not None and np.linalg.norm(tcp - self._last_close) <= t.engage_radius_m:
                self._touch(len(self.cuts) - 1, stamp, body, obstacle, depth)
            else:
                pending = self._pending.setdefault((motion_id, body, obstacle), _Pending(stamp, q.copy(), [], 0.0))
                pending.tcp.append(tcp.copy())
                pending.depth_m = max(pending.depth_m, depth)
        return self._record(found, q, stamp, motion_id)

    def _record(self, found: list[CollisionEvent], q: np.ndarray, stamp: float, motion_id: int) -> list[CollisionEvent]:
        new: list[CollisionEvent] = []
        for ev in found:
            key = (f"{motion_id}:{ev.body}", ev.obstacle)
            if key in self._contact_keys:
                continue
            self._contact_keys.add(key)
            self.collisions.append(ev)
            new.append(ev)
        if new and self._collision_observers:
            self._collision_observers.notify(self, q, stamp, motion_id, list(new))
        return new

    def _touch(self, cut: int, stamp: float, body: str, obstacle: str, depth: float) -> None:
        for ev in self.touches:
            if (ev.cut, ev.body, ev.obstacle) == (cut, body, obstacle):
                ev.depth_m = max(ev.depth_m, depth)
                return
        self.touches.append(TouchEvent(cut, stamp, body, obstacle, depth))

    def reached(self, q: np.ndarray) -> None:
        """The blades reached a cut at q without closing (the planning benchmark executes approaches only): the contacts
        waiting for a close are judged against it as against a close (touches of cut -1, or collisions)."""
        self._engage(self.T_world(q, SHEARS_TCP)[:3, 3], -1)

    def _engage(self, tcp: np.ndarray, cut: int | None = None) -> None:
        """A close at ``tcp`` (the cut just appended to ``cuts``, unless ``cut`` says which): the contacts waiting for a
        close become its touches when every sample of them lay within the engage radius of it, collisions otherwise."""
        self._resolve(tcp, len(self.cuts) - 1 if cut is None else cut)
        self._last_close = tcp.copy()

    def _resolve(self, tcp: np.ndarray | None, cut: int) -> None:
        """The contacts waiting for a close: touches of ``cut`` where every sample lay within the engage radius of
        ``tcp``, collisions otherwise (all of them when ``tcp`` is None)."""
        for (motion_id, body, obstacle), p in sorted(self._pending.items(), key=lambda kv: kv[1].stamp):
            if tcp is not None and max(float(np.linalg.norm(x - tcp)) for x in p.tcp) <= self.touch.engage_radius_m:
                self._touch(cut, p.stamp, body, obstacle, p.depth_m)
            else:
                self._record([CollisionEvent(p.stamp, body, obstacle, p.depth_m, "away from a cut")], p.q, p.stamp,
                             motion_id)
        self._pending = {}

    def settle(self) -> list[CollisionEvent]:
        """The contacts still waiting for a close become collisions (the mission is over: no cut made them touches);
        returns them."""
        before = len(self.collisions)
        self._resolve(None, -1)
        return self.collisions[before:]

    def touch_summary(self) -> dict:
        """Touches per cut (index in ``cuts``: count and deepest overlap, mm) and over the mission."""
        per: dict[int, dict] = {}
        for ev in self.touches:
            d = per.setdefault(ev.cut, {"touches": 0, "deepest_mm": 0.0})
            d["touches"] += 1
            d["deepest_mm"] = round(max(d["deepest_mm"], 1000.0 * ev.depth_m), 3)
        deepest = max((ev.depth_m for ev in self.touches), default=0.0)
        return {"touches": len(self.touches), "cuts_touching": len(per), "deepest_mm": round(1000.0 * deepest, 3),
                "per_cut": {str(k): v for k, v in sorted(per.items())}}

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
        self._engage(p)
        return ev

    def jam(self, q: np.ndarray, stamp: float) -> CutEvent:
        """Record a close that jammed at q: nothing was cut, but the blades were engaged there."""
        ev = CutEvent(stamp, "jam", self.T_world(q, SHEARS_TCP)[:3, 3])
        self.cuts.append(ev)
        self._engage(ev.tcp_world)
        return ev
