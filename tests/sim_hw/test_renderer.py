from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from perception.types import CLASS_IDS, CameraIntrinsics
from sim_hw.config import DepthNoiseConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.renderer import VineRenderer
from sim_hw.views import look_at
from sim_hw.vine_yaml import load_vine_file

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "vines" / "two_regions.yaml"
K = CameraIntrinsics.from_hfov(424, 240, 87.0)


def _project(T_world_camera: np.ndarray, p: np.ndarray) -> tuple[int, int]:
    pc = np.linalg.inv(T_world_camera) @ np.append(p, 1.0)
    u = K.fx * pc[0] / pc[2] + K.cx
    v = K.fy * pc[1] / pc[2] + K.cy
    return int(round(v)), int(round(u))


def test_depth_class_and_instance_are_true_to_the_geometry() -> None:
    vine = load_vine_file(EXAMPLE)
    r = VineRenderer(vine)
    T = look_at(np.array([0.05, -0.30, 0.925]), np.array([0.05, 0.0, 0.925]))
    res = r.render(T, K)
    cy, cx = int(round(K.cy)), int(round(K.cx))
    assert res.class_ids[cy, cx] == CLASS_IDS["cordon"]
    assert res.instance_ids[cy, cx] == 1
    assert res.depth_m[cy, cx] == pytest.approx(0.30 - 0.024, abs=1.5e-3)
    # A point on cane 11 projects onto cane 11 (or one of its nodes).
    cane = vine.organs[11]
    v, u = _project(T, cane.points[1])
    assert res.instance_ids[v, u] in {11, 12, 13, 14}
    assert res.class_ids[v, u] in {CLASS_IDS["cane"], CLASS_IDS["node"]}
    # The bottom row sees the ground beyond the 1.5 m range: background, no depth; with a longer range the
    # depth is the distance to the ground along the optical axis.
    angle = np.arctan((K.height - 1 - K.cy) / K.fy)
    assert res.class_ids[-1, cx] == 0 and res.depth_m[-1, cx] == 0.0
    far = VineRenderer(vine, max_range_m=5.0).render(T, K)
    assert far.depth_m[-1, cx] == pytest.approx(0.925 / np.tan(angle), rel=2e-3)
    assert res.rgb.shape == (K.height, K.width, 3) and res.rgb.dtype == np.uint8
    # Every labelled pixel carries the class of its organ.
    for oid in np.unique(res.instance_ids):
        if oid:
            assert set(np.unique(res.class_ids[res.instance_ids == oid])) == {CLASS_IDS[vine.organs[int(oid)].kind]}


def test_renderer_follows_cuts() -> None:
    vine = load_vine_file(EXAMPLE)
    r = VineRenderer(vine)
    T = look_at(np.array([0.15, -0.35, 1.05]), np.array([0.15, 0.0, 1.05]))
    before = r.render(T, K)
    assert (before.instance_ids == 11).sum() > 50
    vine.cut(11, 0.0)
    after = r.render(T, K)
    assert (after.instance_ids == 11).sum() == 0


def test_bad_pose_is_rejected() -> None:
    r = VineRenderer(load_vine_file(EXAMPLE))
    T = np.eye(4)
    T[0, 0] = np.nan
    with pytest.raises(ValueError, match="T_world_camera"):
        r.render(T, K)


def test_depth_noise_grows_with_range_squared() -> None:
    rng = np.random.default_rng(0)
    cfg = DepthNoiseConfig(grazing_drop_p=0.0, thin_drop_p=0.0, flying_p=0.0)
    for z, sigma in ((0.5, 0.01), (0.3, 0.0036)):
        d = np.full((200, 200), z, np.float32)
        noisy = apply_depth_noise(d, np.ones_like(d), np.zeros_like(d), 400.0, cfg, rng)
        assert np.std(noisy - d) == pytest.approx(sigma, rel=0.05)
    off = apply_depth_noise(d, np.ones_like(d), np.zeros_like(d), 400.0, DepthNoiseConfig(enabled=False), rng)
    assert np.array_equal(off, d)


def test_missing_depth_on_grazing_and_thin_surfaces() -> None:
    rng = np.random.default_rng(1)
    d = np.full((100, 100), 0.5, np.float32)
    cfg = DepthNoiseConfig(flying_p=0.0)
    grazing = apply_depth_noise(d, np.full_like(d, 0.05), np.zeros_like(d), 400.0, cfg, rng)
    assert np.mean(grazing == 0) == pytest.approx(cfg.grazing_drop_p, abs=0.05)
    thin = apply_depth_noise(d, np.ones_like(d), np.full_like(d, 0.0005), 400.0, cfg, rng)  # 0.8 px wide
    assert np.mean(thin == 0) == pytest.approx(cfg.thin_drop_p, abs=0.05)
    thick = apply_depth_noise(d, np.ones_like(d), np.full_like(d, 0.005), 400.0, cfg, rng)
    assert np.mean(thick == 0) == 0.0


def test_flying_pixels_only_at_depth_edges() -> None:
    rng = np.random.default_rng(2)
    d = np.full((60, 60), 0.6, np.float32)
    d[:, :30] = 0.3
    cfg = DepthNoiseConfig(sigma_at_half_m=0.0, grazing_drop_p=0.0, thin_drop_p=0.0, flying_p=1.0)
    noisy = apply_depth_noise(d, np.ones_like(d), np.zeros_like(d), 400.0, cfg, rng)
    changed = np.abs(noisy - d) > 1e-6
    assert changed[:, 29].mean() > 0.9  # the edge column
    assert not changed[:, :28].any() and not changed[:, 31:].any()
    assert np.all((noisy[:, 29] >= 0.3 - 1e-6) & (noisy[:, 29] <= 0.6 + 1e-6))
