"""Benchmarks (kept out of the test suite): ``vineprune bench NAME``."""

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


def bench_recorder(runs: int = 3, seed: int = 1, config=None, workdir: str | None = None) -> dict:
    """The same mission with the recorder off and on, alternately, ``runs`` times each: compute time
    (mission software, not the simulator) and robot time, medians and the ratio."""
    import tempfile
    from pathlib import Path

    from trees.config import Config
    from trees.recorder import open_stream
    from trees.sim_mission import build_sim_mission

    base = config.model_copy(deep=True) if config is not None else Config()
    base.sim.seed = seed
    tmp = Path(workdir or tempfile.mkdtemp(prefix="vineprune-bench-"))
    off, on, robot_off, robot_on = [], [], [], []
    for k in range(runs):
        for recording in (False, True):
            stream = open_stream(f"save:{tmp / f'run{k}.rrd'}") if recording else None
            runner, sim, log = build_sim_mission(base.model_copy(deep=True), recorder_stream=stream)
            res = runner.run()
            if stream is not None:
                stream.flush()
                stream.disconnect()
            (on if recording else off).append(res.compute_time_s)
            (robot_on if recording else robot_off).append(res.robot_time_s)
    med = statistics.median
    return {
        "bench": "recorder",
        "runs": runs,
        "compute_time_s_off_median": round(med(off), 3),
        "compute_time_s_on_median": round(med(on), 3),
        "compute_overhead": round(med(on) / med(off) - 1.0, 4),
        "robot_time_s_off": round(med(robot_off), 3),
        "robot_time_s_on": round(med(robot_on), 3),
        "target_overhead": 0.25,
    }
