"""Synthetic COCO instance-segmentation datasets of the simulated vines (5 organ classes, RLE masks, depth).

Each procedural vine (seed ``seed * 1000 + k``) is seen from ``views_per_vine`` robot-like poses; with ``randomise``
every frame goes through ``domain_randomisation.randomise_frame`` (backgrounds, exposure, blur, noise, depth holes),
so that a network trained on the set does not learn the renderer. Datasets of different seeds share no vine: train
on one seed, hold another out.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pycocotools import mask as mask_utils

from perception.types import CLASS_IDS, ORGAN_CLASSES
from sim_hw.config import SimConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.domain_randomisation import randomise_frame
from sim_hw.export import save_depth_mm, save_rgb
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.sim import truth_params
from sim_hw.views import sample_robot_view


def synth_dataset(out: Path, n: int, seed: int, sim: SimConfig | None = None, views_per_vine: int = 5,
                  min_area_px: int = 20, randomise: bool = True, progress: Callable[[int], None] | None = None) -> dict:
    """Write ``n`` images with COCO annotations to ``out``; return a summary. Deterministic in seed. ``progress``
    is called with the number of images written after each one."""
    if n < 1:
        raise ValueError(f"n: expected at least 1 image, got {n}")
    sim = sim or SimConfig()
    out = Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "depth").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    K = intrinsics_from_config(sim.camera)
    images, annotations = [], []
    ann_id = 1
    vine = renderer = regions = None
    for i in range(n):
        if i % views_per_vine == 0:
            vine = generate_vine(sim.procedural, seed * 1000 + i // views_per_vine)
            renderer = VineRenderer(vine, sim.camera.min_range_m, sim.camera.max_range_m)
            regions = vine.region_truth(truth_params(sim))
        assert vine is not None and renderer is not None and regions is not None
        T = sample_robot_view(vine, regions, rng)
        res = renderer.render(T, K, rng)
        depth = apply_depth_noise(res.depth_m, res.cos_incidence, res.radius_m, K.fx, sim.depth_noise, rng)
        rgb = res.rgb
        if randomise:
            rgb, depth = randomise_frame(rgb, depth, res.cos_incidence == 0.0, rng)
        name = f"{i:06d}"
        save_rgb(out / "images" / f"{name}.png", rgb)
        save_depth_mm(out / "depth" / f"{name}.png", depth)
        images.append({"id": i + 1, "file_name": f"images/{name}.png", "depth_file": f"depth/{name}.png",
                       "width": K.width, "height": K.height, "vine": vine.name,
                       "T_world_camera": np.round(T, 6).tolist()})
        for oid in np.unique(res.instance_ids):
            if oid == 0:
                continue
            m = res.instance_ids == oid
            area = int(m.sum())
            if area < min_area_px:
                continue
            rle = mask_utils.encode(np.asfortranarray(m.astype(np.uint8)))
            bbox = [float(v) for v in mask_utils.toBbox(rle)]
            rle["counts"] = rle["counts"].decode("ascii")
            annotations.append({"id": ann_id, "image_id": i + 1,
                                "category_id": CLASS_IDS[vine.organs[int(oid)].kind],
                                "segmentation": rle, "area": area, "bbox": bbox, "iscrowd": 0,
                                "organ_id": int(oid)})
            ann_id += 1
        if progress is not None:
            progress(i + 1)
    coco = {
        "info": {"description": "vineprune synthetic grapevine organs", "seed": seed, "version": "2",
                 "randomised": randomise},
        "licenses": [],
        "categories": [{"id": CLASS_IDS[c], "name": c, "supercategory": "vine"} for c in ORGAN_CLASSES],
        "images": images,
        "annotations": annotations,
    }
    (out / "annotations.json").write_text(json.dumps(coco))
    per_class = {c: sum(1 for a in annotations if a["category_id"] == CLASS_IDS[c]) for c in ORGAN_CLASSES}
    return {"images": n, "annotations": len(annotations), "per_class": per_class, "out": str(out)}
