"""RGB-D rendering of the simulated vineyard by ray casting (Open3D ``RaycastingScene``).

One render gives colour (shaded, per-organ albedo with texture variation), depth in metres, and per-pixel
class and instance ids, from any camera pose ``T_world_camera`` (optical frame: z forward, x right, y down).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from perception.types import CameraIntrinsics
from sim_hw.meshes import MAT_GROUND, MAT_VINE, SceneMesh, build_scene_mesh
from sim_hw.vine import Vine

SUN = np.array([0.3, -0.4, 1.0]) / np.linalg.norm([0.3, -0.4, 1.0])


@dataclass
class RenderResult:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, 0 = no hit within range
    class_ids: np.ndarray  # (H, W) uint8, 0 = background
    instance_ids: np.ndarray  # (H, W) uint16 organ id, 0 = background
    cos_incidence: np.ndarray  # (H, W) float32 |cos| between ray and surface normal (0 where no hit)
    radius_m: np.ndarray  # (H, W) float32 radius of the organ hit (0 for background)


class VineRenderer:
    """Caches the ray-casting scene of a vine and rebuilds it when the vine changes (e.g. after a cut)."""

    def __init__(self, vine: Vine, min_range_m: float = 0.07, max_range_m: float = 1.5) -> None:
        self.vine = vine
        self.min_range_m = min_range_m
        self.max_range_m = max_range_m
        self._version: int | None = None
        self._scene: o3d.t.geometry.RaycastingScene | None = None
        self.mesh: SceneMesh | None = None
        self._sky_cache: dict[tuple[int, int], np.ndarray] = {}

    def _ensure_scene(self) -> None:
        if self._scene is not None and self._version == self.vine.version:
            return
        self.mesh = build_scene_mesh(self.vine)
        scene = o3d.t.geometry.RaycastingScene()
        # (open3d's stub drops the defaults of Tensor's dtype and device: Tensor(np_array) is the documented call)
        scene.add_triangles(o3d.core.Tensor(self.mesh.vertices), o3d.core.Tensor(self.mesh.triangles))  # type: ignore[call-overload]
        self._scene = scene
        self._version = self.vine.version

    def _sky(self, h: int, w: int) -> np.ndarray:
        key = (h, w)
        if key not in self._sky_cache:
            sky = np.array([0.78, 0.84, 0.90], np.float32) - np.linspace(0.0, 0.12, h, dtype=np.float32)[:, None, None]
            self._sky_cache[key] = np.ascontiguousarray(np.broadcast_to(sky, (h, w, 3)))
        return self._sky_cache[key]

    def render(self, T_world_camera: np.ndarray, intrinsics: CameraIntrinsics,
               rng: np.random.Generator | None = None) -> RenderResult:
        T = np.asarray(T_world_camera, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError("T_world_camera: expected a finite 4x4 transform")
        self._ensure_scene()
        assert self._scene is not None and self.mesh is not None
        w, h = intrinsics.width, intrinsics.height
        extrinsic = np.linalg.inv(T)
        # Open3D casts the ray of pixel (u, v) through (u + 0.5, v + 0.5); shift the principal point so that
        # pixel centres sit at integer coordinates (the OpenCV / RealSense convention used everywhere else).
        K_o3d = intrinsics.K.copy()
        K_o3d[0, 2] += 0.5
        K_o3d[1, 2] += 0.5
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            intrinsic_matrix=o3d.core.Tensor(K_o3d), extrinsic_matrix=o3d.core.Tensor(extrinsic),  # type: ignore[call-overload]
            width_px=w, height_px=h,
        )
        ans = self._scene.cast_rays(rays)
        t_hit = ans["t_hit"].numpy().reshape(-1)
        idx = np.flatnonzero(np.isfinite(t_hit))  # work on the pixels that hit something
        m = self.mesh
        prim = ans["primitive_ids"].numpy().reshape(-1)[idx].astype(np.int64)
        normals = ans["primitive_normals"].numpy().reshape(-1, 3)[idx]
        dirs = rays.numpy().reshape(-1, 6)[idx, 3:]
        th = t_hit[idx]
        n_px = w * h
        depth_hit = (th * (dirs @ T[:3, 2].astype(np.float32))).astype(np.float32)
        in_range = (depth_hit >= self.min_range_m) & (depth_hit <= self.max_range_m)
        depth: np.ndarray = np.zeros(n_px, np.float32)
        depth[idx] = np.where(in_range, depth_hit, 0.0)
        inst: np.ndarray = np.zeros(n_px, np.uint16)
        inst[idx] = m.instance[prim]
        cls: np.ndarray = np.zeros(n_px, np.uint8)
        cls[idx] = m.klass[prim]
        mat = m.material[prim]

        inv_len = 1.0 / np.sqrt(np.einsum("ij,ij->i", dirs, dirs))
        dn = dirs * inv_len[:, None]
        ndotd = np.einsum("ij,ij->i", normals, dn)
        cos_hit = np.abs(ndotd).astype(np.float32)
        normals = normals * np.where(ndotd > 0, -1.0, 1.0).astype(np.float32)[:, None]
        cos_inc: np.ndarray = np.zeros(n_px, np.float32)
        cos_inc[idx] = cos_hit
        # Shading: camera-mounted light plus a sun from above, with a speckle texture on the surface.
        lam_sun = np.clip(normals @ SUN.astype(np.float32), 0.0, 1.0)
        pts = T[:3, 3].astype(np.float32) + dn * th[:, None]
        cell = np.floor(pts * (1.0 / 0.003))
        speckle = np.modf(np.abs(np.sin(cell @ np.array([12.9898, 78.233, 37.719], np.float32)) * 43758.5453))[0]
        stripes = 0.5 + 0.5 * np.sin(pts @ np.array([90.0, 35.0, 220.0], np.float32))
        textured = (mat == MAT_VINE) | (mat == MAT_GROUND)
        tex = np.where(textured, 0.82 + 0.22 * speckle + 0.08 * stripes, 1.0).astype(np.float32)
        shade = (0.30 + 0.55 * cos_hit + 0.30 * lam_sun) * tex
        col: np.ndarray = np.empty((n_px, 3), np.float32)
        col[:] = self._sky(h, w).reshape(-1, 3)
        col[idx] = m.albedo[prim] * shade[:, None]
        col = col.reshape(h, w, 3)
        if rng is not None:
            col += rng.normal(0.0, 0.008, col.shape).astype(np.float32)
        rgb = (np.clip(col, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
        radius: np.ndarray = np.zeros(n_px, np.float32)
        radius[idx] = m.radius[prim]
        depth, cls, inst = depth.reshape(h, w), cls.reshape(h, w), inst.reshape(h, w)
        cos_inc, radius = cos_inc.reshape(h, w), radius.reshape(h, w)
        return RenderResult(rgb, depth, cls, inst, cos_inc, radius)
