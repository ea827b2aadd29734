"""The segmenter interface: one RGB-D frame in, the organ instances it shows out.

Implementations: the oracle segmenter of the simulator (``sim_hw.oracle_segmenter``, true masks degraded by a
noise model calibrated to the thesis' network) and, later, the Mask R-CNN network. Fusion only sees
``Instance`` objects, so it cannot tell which one produced them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from perception.types import Instance, RGBDFrame


class SegmenterError(RuntimeError):
    """A segmenter could not segment a frame (the message says why)."""


class Segmenter(ABC):
    """Turns a frame into organ instances.

    Contract of :meth:`segment`: a list (possibly empty) of :class:`Instance`, each with a boolean mask of the
    frame's shape ``(height, width)``, a class from ``ORGAN_CLASSES``, a confidence score in [0, 1] and an
    id unique within this frame. Ids carry no meaning across frames (a network numbers its detections anew in
    every image); fusion associates instances across views geometrically. A negative id means the segmenter
    gives the mask's class but no instance identity (a semantic mask); fusion clusters such points itself.
    Masks may overlap (fusion keeps the higher score per pixel).
    """

    @abstractmethod
    def segment(self, frame: RGBDFrame) -> list[Instance]:
        """The organ instances visible in ``frame``."""


def check_instances(frame: RGBDFrame, instances: list[Instance], where: str = "instances") -> None:
    """Raise ``ValueError`` naming the offending instance when masks, scores or ids break the contract."""
    shape = (frame.intrinsics.height, frame.intrinsics.width)
    seen: set[int] = set()
    for k, inst in enumerate(instances):
        label = f"{where}[{k}] ({inst.class_name}, id {inst.id})"
        mask = np.asarray(inst.mask)
        if mask.shape != shape:
            raise ValueError(f"{label}.mask: expected shape {shape}, got {mask.shape}")
        if mask.dtype != bool:
            raise ValueError(f"{label}.mask: expected a boolean mask, got {mask.dtype}")
        if not np.isfinite(inst.score) or not 0.0 <= float(inst.score) <= 1.0:
            raise ValueError(f"{label}.score: expected a confidence in [0, 1], got {inst.score!r}")
        if inst.id >= 0:
            if inst.id in seen:
                raise ValueError(f"{label}.id: duplicate instance id {inst.id} in one frame")
            seen.add(inst.id)
