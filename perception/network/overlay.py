"""What a person looks at after ``vineprune seg infer``: the frame with each instance's mask tinted by class and
outlined, and the instances as files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.ndimage import binary_erosion

from perception.types import CLASS_COLOURS, ORGAN_CLASSES, Instance


def overlay(rgb: np.ndarray, instances: list[Instance], alpha: float = 0.45) -> np.ndarray:
    """An (H, W, 3) uint8 image: ``rgb`` with every mask tinted by its class and its outline drawn, lowest score
    first (the best mask on top)."""
    img = rgb.astype(np.float32).copy()
    for inst in sorted(instances, key=lambda i: i.score):
        tint = np.array(CLASS_COLOURS.get(inst.class_name, (255, 255, 255)), np.float32)
        img[inst.mask] = (1.0 - alpha) * img[inst.mask] + alpha * tint
        edge = inst.mask & ~binary_erosion(inst.mask, iterations=1)
        img[edge] = tint
    return np.clip(img, 0, 255).astype(np.uint8)


def write_inference(out: str | Path, rgb: np.ndarray, instances: list[Instance]) -> dict:
    """Write ``overlay.png``, ``instances.png`` (16-bit: pixel = 1 + index of the best-scoring instance there, 0 none)
    and ``instances.json`` (class, score, id, area, bbox x0 y0 x1 y1) to ``out``; return the JSON's content."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    Image.fromarray(overlay(rgb, instances)).save(out / "overlay.png")
    index = np.zeros(rgb.shape[:2], np.uint16)
    rows = []
    for k, inst in sorted(enumerate(instances), key=lambda p: p[1].score):
        index[inst.mask] = k + 1
    for k, inst in enumerate(instances):
        ys, xs = np.nonzero(inst.mask)
        rows.append({"index": k + 1, "class": inst.class_name, "score": round(float(inst.score), 4), "id": inst.id,
                     "area_px": int(inst.mask.sum()), "bbox": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1]})
    Image.fromarray(index).save(out / "instances.png")
    summary = {"instances": rows, "per_class": {c: sum(r["class"] == c for r in rows) for c in ORGAN_CLASSES}}
    (out / "instances.json").write_text(json.dumps(summary, indent=1))
    return summary
