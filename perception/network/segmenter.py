"""The learned segmenter: a trained Mask R-CNN checkpoint behind the ``Segmenter`` interface.

It sees only the frame's colour image (never ``frame.extras``, where the simulator keeps the truth), so it runs on
the D405's images as on the renders. Detections under ``score_threshold`` are dropped (the thesis counts organs at
confidence 0.7); each mask is the network's soft mask over 0.5. Ids number the detections of one frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from perception.network.checkpoint import load_checkpoint
from perception.network.coco import to_tensor
from perception.segmenter import Segmenter
from perception.types import Instance, RGBDFrame


def predict(model: torch.nn.Module, rgb: np.ndarray, device: str = "cpu", min_score: float = 0.05) -> dict[str, np.ndarray]:
    """The network's detections in an (H, W, 3) uint8 image scoring over ``min_score`` (torchvision's box score
    threshold; COCO's evaluations keep 0.05 and up): ``boxes`` (N, 4), ``labels`` (N,), ``scores`` (N,), ``masks``
    (N, H, W) soft masks in [0, 1], highest score first."""
    model.roi_heads.score_thresh = min_score  # type: ignore[union-attr]
    with torch.inference_mode():
        out = model([to_tensor(rgb).to(device)])[0]
    return {"boxes": out["boxes"].cpu().numpy(), "labels": out["labels"].cpu().numpy(),
            "scores": out["scores"].cpu().numpy(), "masks": out["masks"][:, 0].cpu().numpy()}


class NetworkSegmenter(Segmenter):
    """Organ instances of a frame by the network of ``path`` (``checkpoint.load_checkpoint``: refused in one line
    when it is not a checkpoint or knows other classes than ``ORGAN_CLASSES``)."""

    def __init__(self, path: str | Path, score_threshold: float = 0.7, device: str = "cpu",
                 threads: int | None = None) -> None:
        if not 0.0 <= score_threshold <= 1.0:
            raise ValueError(f"score_threshold: expected a confidence in [0, 1], got {score_threshold}")
        if threads is not None and threads < 1:
            raise ValueError(f"threads: expected at least 1, got {threads}")
        if threads:
            torch.set_num_threads(threads)
        self.checkpoint = load_checkpoint(path, device=device)
        self.classes = self.checkpoint.spec.classes
        self.score_threshold = score_threshold
        self.device = device

    def segment(self, frame: RGBDFrame) -> list[Instance]:
        # torchvision drops boxes under the threshold before its mask head: no mask is made and pasted for nothing
        det = predict(self.checkpoint.model, frame.rgb, self.device, min_score=self.score_threshold)
        instances: list[Instance] = []
        for label, score, soft in zip(det["labels"], det["scores"], det["masks"], strict=True):
            if score < self.score_threshold:
                continue
            mask = soft > 0.5
            if not mask.any():
                continue
            instances.append(Instance(self.classes[int(label) - 1], mask, float(score), len(instances)))
        return instances
