"""The Gen3 + shears + D405 model, loaded by pinocchio: FK for any frame, Jacobians, limits, collision bodies."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import cast

import numpy as np
import pinocchio as pin

from core.frames import BASE, END_EFFECTOR, SHEARS_TCP
from planning.config import RobotConfig
from planning.gen3_urdf import ToolSpec, gen3_urdf

JOINT_NAMES: tuple[str, ...] = tuple(f"joint_{i}" for i in range(1, 8))
ARM_LINKS: tuple[str, ...] = (
    BASE,
    "shoulder_link",
    "half_arm_1_link",
    "half_arm_2_link",
    "forearm_link",
    "spherical_wrist_1_link",
    "spherical_wrist_2_link",
    "bracelet_link",
)


@dataclass(frozen=True)
class CollisionBody:
    """One collision primitive attached to a frame: ``capsule`` or ``cylinder`` (radius, length) or ``box``
    (size xyz).

    ``T_frame_body`` places the primitive (its axis is the body's z axis) in the frame ``frame``.
    """

    name: str
    frame: str
    shape: str
    dims: tuple[float, ...]
    T_frame_body: np.ndarray

    @property
    def bounding_radius(self) -> float:
        """Radius (m) of a sphere about the body's origin that holds the whole primitive."""
        if self.shape == "capsule":
            return self.dims[0] + self.dims[1] / 2
        if self.shape == "cylinder":
            return float(np.hypot(self.dims[0], self.dims[1] / 2))
        return float(np.linalg.norm(self.dims) / 2)


def fcl_geometry(body: CollisionBody):
    """The python-fcl geometry of a collision body."""
    import fcl

    if body.shape == "capsule":
        return fcl.Capsule(*body.dims)
    if body.shape == "cylinder":
        return fcl.Cylinder(*body.dims)
    return fcl.Box(*body.dims)


def rpy_to_matrix(rpy: Sequence[float] | np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) to a rotation matrix."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def make_transform(xyz: Sequence[float] | np.ndarray, rpy: Sequence[float] | np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def tool_spec_from_config(cfg: RobotConfig) -> ToolSpec:
    return ToolSpec(
        shears=cfg.shears,
        hand_eye_xyz=cast("tuple[float, float, float]", tuple(cfg.hand_eye.xyz_m)),
        hand_eye_rpy=cast("tuple[float, float, float]", tuple(cfg.hand_eye.rpy_rad)),
    )


class RobotModel:
    """Kinematics of the Gen3 with the shears and the wrist camera.

    All poses are 4x4 homogeneous transforms expressed in ``base_link`` (``T_base_<frame>``).
    Configurations are 7-vectors in the order ``joint_1 .. joint_7`` (rad).
    """

    def __init__(self, config: RobotConfig | None = None) -> None:
        self.config = config or RobotConfig()
        self.urdf = gen3_urdf(tool_spec_from_config(self.config))
        self.model = pin.buildModelFromXML(self.urdf)
        self.data = self.model.createData()
        if self.model.nq != 7 or self.model.nv != 7:
            raise RuntimeError(f"expected a 7-DoF model, pinocchio built nq={self.model.nq}")
        names = tuple(self.model.names[1:])
        if names != JOINT_NAMES:
            raise RuntimeError(f"unexpected joint order {names}")
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        lim = self.config.limits
        self.vmax = np.array(self.model.velocityLimit, dtype=float) * lim.velocity_scale
        self.amax = np.array(lim.acceleration_rad_s2, dtype=float) * lim.acceleration_scale
        self.jmax = np.array(lim.jerk_rad_s3, dtype=float)
        self._frame_ids = {f.name: i for i, f in enumerate(self.model.frames)}

    # ---------------------------------------------------------------- basics
    @property
    def joint_names(self) -> tuple[str, ...]:
        return JOINT_NAMES

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(self._frame_ids)

    def frame_id(self, frame: str) -> int:
        try:
            return self._frame_ids[frame]
        except KeyError:
            raise ValueError(f"unknown frame {frame!r}; known frames: {', '.join(sorted(self._frame_ids))}") from None

    def check_q(self, q: np.ndarray | list[float], name: str = "q") -> np.ndarray:
        """Return q as a float array of shape (7,), or raise ValueError naming the problem."""
        arr = np.asarray(q, dtype=float)
        if arr.shape != (7,):
            raise ValueError(f"{name}: expected 7 joint values (joint_1..joint_7), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: non-finite joint value in {arr.tolist()}")
        return arr

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        q = self.check_q(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def named(self, name: str) -> np.ndarray:
        try:
            return np.array(getattr(self.config.named, name), dtype=float)
        except AttributeError:
            known = ", ".join(self.config.named.model_fields)
            raise ValueError(f"unknown named configuration {name!r}; known: {known}") from None

    # ---------------------------------------------------------------- kinematics
    def _update(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, q)

    def fk(self, q: np.ndarray, frame: str = END_EFFECTOR) -> np.ndarray:
        """T_base_frame at configuration q."""
        q = self.check_q(q)
        fid = self.frame_id(frame)
        self._update(q)
        return np.array(self.data.oMf[fid].homogeneous)

    def fk_frames(self, q: np.ndarray, frames: tuple[str, ...] | list[str]) -> dict[str, np.ndarray]:
        """T_base_frame for several frames with one forward pass."""
        q = self.check_q(q)
        ids = [self.frame_id(f) for f in frames]
        self._update(q)
        return {f: np.array(self.data.oMf[i].homogeneous) for f, i in zip(frames, ids, strict=True)}

    def joint_origin(self, joint: str, q: np.ndarray | None = None) -> np.ndarray:
        """Where ``joint``'s axis frame lies in base_link at configuration q (the zero configuration by default)."""
        q = np.zeros(7) if q is None else self.check_q(q)
        jid = self.model.getJointId(joint)
        if jid >= self.model.njoints:
            raise ValueError(f"unknown joint {joint!r}; known joints: {', '.join(self.model.names[1:])}")
        pin.forwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMi[jid].translation)

    def tool_axis_offset(self, joint: str, frame: str = SHEARS_TCP) -> float:
        """How far ``frame`` lies ahead of ``joint``'s origin along the frame's z axis (the tool axis) at the zero
        configuration, m (for a wrist joint: where the wrist centre lies behind the tool)."""
        T = self.fk(np.zeros(7), frame)
        return float((T[:3, 3] - self.joint_origin(joint)) @ T[:3, 2])

    def jacobian(self, q: np.ndarray, frame: str = SHEARS_TCP, world_aligned: bool = True) -> np.ndarray:
        """6x7 frame Jacobian [linear; angular]; expressed in base_link axes at the frame origin by default."""
        q = self.check_q(q)
        fid = self.frame_id(frame)
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED if world_aligned else pin.ReferenceFrame.LOCAL
        return np.array(pin.computeFrameJacobian(self.model, self.data, q, fid, ref))

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        return rng.uniform(self.lower + margin, self.upper - margin)

    # ---------------------------------------------------------------- collision geometry
    @cached_property
    def collision_bodies(self) -> tuple[CollisionBody, ...]:
        """Collision primitives read from the URDF: the arm links' cylinders (``*_capsule``) become capsules
        (conservative at the joints), the shears' motor body stays a flat-fronted cylinder (a capsule's cap
        would reach 3.5 cm towards the blades, where the organ being cut is), boxes stay boxes."""
        bodies: list[CollisionBody] = []
        root = ET.fromstring(self.urdf)
        # Fixed links are merged into their parent frame by pinocchio; attach to the link's own frame.
        for link in root.findall("link"):
            lname = link.get("name", "")
            for coll in link.findall("collision"):
                origin = coll.find("origin")
                xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else [0, 0, 0]
                rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()] if origin is not None else [0, 0, 0]
                geom = coll.find("geometry")
                assert geom is not None
                cyl, box = geom.find("cylinder"), geom.find("box")
                dims: tuple[float, ...]
                if cyl is not None:
                    name = coll.get("name", lname)
                    shape = "capsule" if name.endswith("_capsule") else "cylinder"
                    dims = (float(cast(str, cyl.get("radius"))), float(cast(str, cyl.get("length"))))
                elif box is not None:
                    shape, dims = "box", tuple(float(v) for v in cast(str, box.get("size")).split())
                else:  # pragma: no cover - the generator writes only these two
                    raise ValueError(f"unsupported collision geometry in link {lname}")
                bodies.append(CollisionBody(coll.get("name", lname), lname, shape, dims, make_transform(xyz, rpy)))
        return tuple(bodies)

    @cached_property
    def collision_frames(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(b.frame for b in self.collision_bodies))

    @cached_property
    def _body_layout(self) -> tuple[list[int], np.ndarray, np.ndarray]:
        """Frame ids of the collision frames, each body's index among them, and the bodies' T_frame_body."""
        ids = [self.frame_id(f) for f in self.collision_frames]
        index = np.array([self.collision_frames.index(b.frame) for b in self.collision_bodies], int)
        return ids, index, np.array([b.T_frame_body for b in self.collision_bodies])

    def body_transforms(self, q: np.ndarray) -> np.ndarray:
        """The collision bodies' poses T_base_body at q, stacked (n, 4, 4) in ``collision_bodies`` order."""
        q = self.check_q(q)
        ids, index, T_frame_body = self._body_layout
        self._update(q)
        frames = np.array([self.data.oMf[i].homogeneous for i in ids])
        return frames[index] @ T_frame_body

    def body_poses(self, q: np.ndarray) -> list[tuple[CollisionBody, np.ndarray]]:
        """Each collision body with its pose T_base_body at q."""
        return list(zip(self.collision_bodies, self.body_transforms(q), strict=True))
