"""The fake D405: renders the simulated vine from the arm's current camera pose."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from core.frames import CAMERA_OPTICAL
from hardware.interfaces import Camera, CameraError
from perception.types import CameraIntrinsics, RGBDFrame
from sim_hw.clock import SimClock
from sim_hw.config import CameraConfig, DepthNoiseConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.fake_arm import FakeArm
from sim_hw.faults import FaultPlan
from sim_hw.pose_streams import PoseStreams
from sim_hw.renderer import VineRenderer
from sim_hw.world import SimWorld


def depth_with_holes(depth: np.ndarray, rng: np.random.Generator, cover: float = 0.4) -> np.ndarray:
    """``depth`` with no return (0) over random blobs covering about ``cover`` of the image (the ``depth_holes``
    fault: sunlight, a wet or dark surface, the D405 out of its range)."""
    h, w = depth.shape
    noise = ndimage.gaussian_filter(rng.standard_normal((h // 8 + 1, w // 8 + 1)), 2.0)
    holes = np.kron(noise > np.quantile(noise, 1.0 - cover), np.ones((8, 8), bool))[:h, :w]
    out = depth.copy()
    out[holes] = 0.0
    return out


def intrinsics_from_config(cfg: CameraConfig) -> CameraIntrinsics:
    return CameraIntrinsics.from_hfov(cfg.width, cfg.height, cfg.hfov_deg)


class FakeCamera(Camera):
    """Each capture renders colour, noisy depth and the true class / instance ids (in ``extras``). A capture's noise
    is drawn from the stream of its camera pose (``sim_hw.pose_streams``): the same view gets the same noise
    whatever the mission did before it."""

    def __init__(self, world: SimWorld, arm: FakeArm, clock: SimClock, cfg: CameraConfig | None = None,
                 noise: DepthNoiseConfig | None = None, faults: FaultPlan | None = None, seed: int = 0) -> None:
        self.world = world
        self.arm = arm
        self.clock = clock
        self.cfg = cfg or CameraConfig()
        self.noise = noise or DepthNoiseConfig()
        self.faults = faults or FaultPlan()
        self.intrinsics = intrinsics_from_config(self.cfg)
        self.renderer = VineRenderer(world.vine, self.cfg.min_range_m, self.cfg.max_range_m)
        self.streams = PoseStreams(seed, 31)
        self.captures = 0

    def capture(self) -> RGBDFrame:
        """Render the view from where the arm is (from where it was ``lag`` s ago for a ``slow_camera`` frame, stamped
        then). CameraError for a dropped frame, and for a late one older than ``max_age_s``. A ``pose_error`` frame
        (taken on the move) carries a camera pose off by ``by`` m from the one it was rendered from."""
        now = self.clock.now()
        if self.faults.opportunity("camera_drop", now) is not None:
            raise CameraError("frame dropped")
        stamp, q = now, self.arm.q.copy()
        if (slow := self.faults.opportunity("slow_camera", now)) is not None:
            if slow.lag > self.cfg.max_age_s:
                raise CameraError(f"stale frame ({slow.lag:.2f} s old)")
            stamp = now - slow.lag
            q = self.arm.q_at(stamp)
        T_base_camera = self.world.robot.fk(q, CAMERA_OPTICAL)
        T_world_camera = self.world.T_world_base @ T_base_camera
        rng = self.streams.next(T_world_camera)
        res = self.renderer.render(T_world_camera, self.intrinsics, rng)
        depth = apply_depth_noise(res.depth_m, res.cos_incidence, res.radius_m, self.intrinsics.fx, self.noise, rng)
        if self.faults.opportunity("depth_holes", now) is not None:
            depth = depth_with_holes(depth, rng)
        # Like the D405 (and the ROS camera adapter reading one), a measurement outside the range is no depth: the
        # noise may push a return near the far end past it.
        depth[(depth < self.cfg.min_range_m) | (depth > self.cfg.max_range_m)] = 0.0
        moving = bool(np.any(np.abs(self.arm.qd) > 1e-9))  # at rest the pose does not depend on when it was read
        if moving and (off := self.faults.opportunity("pose_error", now)) is not None:
            direction = self.faults.rng.normal(size=3)
            T_base_camera = T_base_camera.copy()
            T_base_camera[:3, 3] += off.by * direction / np.linalg.norm(direction)
        self.captures += 1
        return RGBDFrame(
            res.rgb, depth, self.intrinsics, T_base_camera, stamp,
            extras={"class_ids": res.class_ids, "instance_ids": res.instance_ids, "depth_true_m": res.depth_m,
                    "q": q},
        )
