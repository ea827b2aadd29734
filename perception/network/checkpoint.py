"""Network checkpoints: the weights with the spec they were trained with, and, while training, enough to resume.

A checkpoint is one ``torch.save`` file holding a dict: ``format`` (``FORMAT``), ``spec`` (``ModelSpec.to_json``),
``model`` (the state dict), and while training ``optimizer``, ``scheduler``, ``step``, ``total_steps``, ``seed``
and ``history`` (the loss every few steps). It is loaded with ``weights_only`` (tensors and plain containers only:
a file from elsewhere cannot run code) and refused, in one line that says why, when it is not a file, not a
checkpoint, or trained on other classes than the ones asked for. It is written to a temporary file and renamed, so
an interrupted save leaves the previous checkpoint whole.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torchvision.models.detection import MaskRCNN

from perception.network.model import ModelSpec, build_model
from perception.types import ORGAN_CLASSES

FORMAT = "vineprune-maskrcnn-1"


class CheckpointError(ValueError):
    """A checkpoint could not be used (the message names the file and why)."""


@dataclass
class Checkpoint:
    """A loaded checkpoint: the network (in eval mode, on ``device``), its spec and the training state saved with it."""

    model: MaskRCNN
    spec: ModelSpec
    path: Path
    state: dict[str, Any] = field(default_factory=dict)


def save_checkpoint(path: str | Path, model: torch.nn.Module, spec: ModelSpec, **state: Any) -> None:
    """Write ``model``'s weights, ``spec`` and any training ``state`` (plain values and state dicts) to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "spec": spec.to_json(), "model": model.state_dict(), **state}
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint's dict, checked to be one (``CheckpointError`` otherwise)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises pickle, zip and runtime errors alike for a file that is not its own
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(e).__name__}: {str(e).splitlines()[0][:120]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a vineprune segmentation checkpoint (format {FORMAT!r} expected)")
    try:
        ModelSpec.from_json(payload["spec"])
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: spec: {e}") from None
    return payload


def load_checkpoint(path: str | Path, classes: tuple[str, ...] | None = ORGAN_CLASSES, device: str = "cpu") -> Checkpoint:
    """The network of ``path`` ready to run. ``classes``: the class list the caller needs, in order (None: any);
    a checkpoint trained on others is refused, naming the classes that differ."""
    payload = read_checkpoint(path)
    spec = ModelSpec.from_json(payload["spec"])
    if classes is not None and tuple(spec.classes) != tuple(classes):
        missing = [c for c in classes if c not in spec.classes]
        extra = [c for c in spec.classes if c not in classes]
        what = "; ".join(p for p in (f"missing {missing}" if missing else "", f"unknown {extra}" if extra else "") if p)
        raise CheckpointError(f"{path}: trained on classes {list(spec.classes)}, expected {list(classes)}"
                              + (f" ({what})" if what else " (another order)"))
    model = build_model(spec)
    try:
        model.load_state_dict(payload["model"])
    except (KeyError, RuntimeError) as e:
        raise CheckpointError(f"{path}: weights do not fit {spec.arch} ({str(e).splitlines()[0][:120]})") from None
    model.to(device).eval()
    state = {k: v for k, v in payload.items() if k not in ("format", "spec", "model")}
    return Checkpoint(model, spec, Path(path), state)
