"""``vineprune bench seg``: the organ network's time a frame on rendered 848x480 views of procedural vines.

Times ``NetworkSegmenter.segment`` (the network, thresholding and the masks at frame size, what a mission waits
for) for the checkpoint given, and for the thesis' architecture (ResNet-50 FPN at the frame's own height, as
Detectron2 would run it on a D405 frame) built untrained: the reference's cost on this machine, not its accuracy
(an untrained head keeps up to 100 detections, so its time is an upper bound of what a trained one would take).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from perception.network.checkpoint import save_checkpoint
from perception.network.model import ModelSpec, build_model
from perception.network.segmenter import NetworkSegmenter
from perception.types import RGBDFrame
from sim_hw.config import SimConfig
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.sim import truth_params
from sim_hw.views import sample_robot_view


def _frames(sim: SimConfig, n: int, seed: int) -> list[RGBDFrame]:
    vine = generate_vine(sim.procedural, seed)
    regions = vine.region_truth(truth_params(sim))
    K = intrinsics_from_config(sim.camera)
    renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        res = renderer.render(sample_robot_view(vine, regions, rng), K, rng)
        out.append(RGBDFrame(res.rgb, res.depth_m, K, np.eye(4), 0.0))
    return out


def _time(seg: NetworkSegmenter, frames: list[RGBDFrame], warmup: int) -> dict:
    times, counts = [], []
    for i, frame in enumerate(frames):
        t = time.perf_counter()
        found = seg.segment(frame)
        if i >= warmup:
            times.append(time.perf_counter() - t)
            counts.append(len(found))
    spec = seg.checkpoint.spec
    return {"arch": spec.arch, "input": [spec.min_size, spec.max_size],
            "frame_s_median": round(statistics.median(times), 3), "frame_s_p95": round(float(np.percentile(times, 95)), 3),
            "instances_median": float(np.median(counts))}


def bench_seg(model: str | Path | None, sim: SimConfig | None = None, frames: int = 10, seed: int = 0, warmup: int = 2,
              reference: bool = True, score_threshold: float = 0.7, threads: int | None = None) -> dict:
    """The figures of the module docstring as one JSON-ready dict. ``model``: a checkpoint (None: the CPU
    configuration untrained, for its cost alone)."""
    sim = sim or SimConfig()
    if threads:
        torch.set_num_threads(threads)
    views = _frames(sim, frames + warmup, seed)
    out: dict = {"bench": "seg", "frames": frames, "width": sim.camera.width, "height": sim.camera.height,
                 "threads": torch.get_num_threads(), "target_s": 1.0}
    with tempfile.TemporaryDirectory() as tmp:
        if model is None:
            model = Path(tmp) / "untrained.pt"
            save_checkpoint(model, build_model(ModelSpec()), ModelSpec())
        out["model"] = {"checkpoint": str(model) if Path(model).parent != Path(tmp) else "untrained",
                        **_time(NetworkSegmenter(model, score_threshold), views, warmup)}
        if reference:
            spec = ModelSpec(arch="resnet50_fpn", min_size=sim.camera.height, max_size=sim.camera.width)
            ref = Path(tmp) / "resnet50.pt"
            torch.manual_seed(0)
            save_checkpoint(ref, build_model(spec), spec)
            out["resnet50_fpn_untrained"] = _time(NetworkSegmenter(ref, 0.0), views, warmup)
    return out
