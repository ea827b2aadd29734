"""``vineprune bench render``: the time of one simulated RGB-D frame with its masks and depth noise."""

from __future__ import annotations

import statistics
import time

import numpy as np

from sim_hw.config import SimConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.sim import truth_params
from sim_hw.views import sample_robot_view


def bench_render(sim: SimConfig, frames: int = 30, seed: int = 0, warmup: int = 3) -> dict:
    """Median time of one RGB-D + class/instance mask frame (with depth noise) of a procedural vine."""
    vine = generate_vine(sim.procedural, seed)
    regions = vine.region_truth(truth_params(sim))
    K = intrinsics_from_config(sim.camera)
    renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
    rng = np.random.default_rng(seed)
    t_build = time.perf_counter()
    renderer.render(sample_robot_view(vine, regions, rng), K, rng)
    build_ms = (time.perf_counter() - t_build) * 1000.0
    times = []
    for i in range(warmup + frames):
        T = sample_robot_view(vine, regions, rng)
        t = time.perf_counter()
        res = renderer.render(T, K, rng)
        apply_depth_noise(res.depth_m, res.cos_incidence, res.radius_m, K.fx, sim.depth_noise, rng)
        dt = (time.perf_counter() - t) * 1000.0
        if i >= warmup:
            times.append(dt)
    return {
        "bench": "render",
        "frame_ms_median": round(statistics.median(times), 2),
        "frame_ms_p95": round(float(np.percentile(times, 95)), 2),
        "first_frame_ms": round(build_ms, 2),
        "frames": frames,
        "width": K.width,
        "height": K.height,
        "triangles": int(len(renderer.mesh.triangles)) if renderer.mesh is not None else 0,
        "organs": len(vine.organs),
        "depth_noise": sim.depth_noise.enabled,
        "target_ms": 150,
    }
