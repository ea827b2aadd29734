"""A COCO instance-segmentation folder as training and evaluation data for the organ network.

The folder holds ``annotations.json`` (COCO: ``images``, ``annotations`` with RLE or polygon ``segmentation``,
``categories``) and the images at the paths its ``file_name`` fields give, relative to the folder: what
``vineprune dataset synth`` writes, and what any annotation tool exports for labelled photos. Categories are matched
to the network's classes *by name*, so a tool's own category ids do not matter; a category the network does not
know is refused by name (``CocoError``), a class with no category is allowed (a set without nodes trains the rest).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image, UnidentifiedImageError
from pycocotools import mask as mask_utils


class CocoError(ValueError):
    """A COCO folder or one of its files could not be read (the message names the file and the field)."""


@dataclass
class CocoSet:
    """The parsed annotations of one folder: images in file order, their annotations (each checked, its mask
    decodable at its image's size, with ``id``, ``iscrowd``, ``area`` and ``bbox`` filled in where the file left
    them out),
    and the label (1-based index in ``classes``) of each category id."""

    root: Path
    classes: tuple[str, ...]
    images: list[dict[str, Any]]
    annotations: dict[int, list[dict[str, Any]]] = field(default_factory=dict)
    label_of: dict[int, int] = field(default_factory=dict)
    categories: list[dict[str, Any]] = field(default_factory=list)

    @property
    def category_of(self) -> dict[int, int]:
        """The dataset's category id of each label."""
        return {label: cat for cat, label in self.label_of.items()}

    def to_coco(self) -> dict[str, Any]:
        """The checked annotations as a COCO dict (what pycocotools' ``COCO`` indexes)."""
        return {"images": self.images, "categories": self.categories,
                "annotations": [a for anns in self.annotations.values() for a in anns]}


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
        raise CocoError(f"{where}: expected an integer, got {value!r}")
    return int(value)


def _categories(coco: dict, path: Path, classes: tuple[str, ...]) -> dict[int, int]:
    label_of: dict[int, int] = {}
    names: set[str] = set()
    for k, cat in enumerate(coco["categories"]):
        name = cat.get("name") if isinstance(cat, dict) else None
        if name not in classes:
            raise CocoError(f"{path}: categories[{k}].name: {name!r} is not one of the network's classes {list(classes)}")
        if name in names:
            raise CocoError(f"{path}: categories[{k}].name: {name!r} names a second category")
        names.add(name)
        label_of[_int(cat.get("id"), f"{path}: categories[{k}].id")] = classes.index(name) + 1
    return label_of


def _annotation(a: Any, k: int, path: Path, sizes: dict[int, tuple[int, int]], label_of: dict[int, int]) -> dict:
    """Annotation ``k`` checked, its mask decoded once (the area, and that it fits its image)."""
    where = f"{path}: annotations[{k}]"
    if not isinstance(a, dict) or not {"image_id", "category_id", "segmentation"} <= a.keys():
        raise CocoError(f"{where}: expected image_id, category_id and segmentation")
    image_id = _int(a["image_id"], f"{where}.image_id")
    if image_id not in sizes:
        raise CocoError(f"{where}.image_id: {image_id} is no image of the file")
    if _int(a["category_id"], f"{where}.category_id") not in label_of:
        raise CocoError(f"{where}.category_id: {a['category_id']} is no category of the file")
    h, w = sizes[image_id]
    mask = decode_mask(a["segmentation"], h, w, f"{where}.segmentation")
    filled: dict[str, Any] = {"id": _int(a.get("id", k + 1), f"{where}.id"),
                              "iscrowd": _int(a.get("iscrowd", 0), f"{where}.iscrowd"),
                              "area": float(a.get("area", mask.sum()))}
    if "bbox" not in a:
        filled["bbox"] = [float(v) for v in mask_utils.toBbox(mask_utils.encode(np.asfortranarray(mask.astype(np.uint8))))]
    return {**a, **filled}


def read_coco(root: str | Path, classes: tuple[str, ...]) -> CocoSet:
    """Parse and check ``root/annotations.json`` against the network's ``classes`` (``CocoError`` naming the field)."""
    root = Path(root)
    path = root / "annotations.json"
    if not path.is_file():
        raise CocoError(f"{path}: no such file (a COCO folder holds annotations.json and its images)")
    try:
        coco = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CocoError(f"{path}: not JSON ({e})") from None
    if not isinstance(coco, dict):
        raise CocoError(f"{path}: expected a COCO object, got {type(coco).__name__}")
    for key in ("images", "annotations", "categories"):
        if not isinstance(coco.get(key), list):
            raise CocoError(f"{path}: {key}: expected a list")
    label_of = _categories(coco, path, classes)
    images = []
    sizes: dict[int, tuple[int, int]] = {}
    for k, im in enumerate(coco["images"]):
        if not isinstance(im, dict) or not {"id", "file_name", "width", "height"} <= im.keys():
            raise CocoError(f"{path}: images[{k}]: expected id, file_name, width and height")
        image_id = _int(im["id"], f"{path}: images[{k}].id")
        h, w = _int(im["height"], f"{path}: images[{k}].height"), _int(im["width"], f"{path}: images[{k}].width")
        if image_id in sizes:
            raise CocoError(f"{path}: images[{k}].id: {image_id} is the id of an earlier image")
        if h < 1 or w < 1:
            raise CocoError(f"{path}: images[{k}]: width and height must be positive, got {w}x{h}")
        sizes[image_id] = (h, w)
        images.append({**im, "id": image_id, "height": h, "width": w})
    anns: dict[int, list[dict[str, Any]]] = {i: [] for i in sizes}
    for k, a in enumerate(coco["annotations"]):
        ann = _annotation(a, k, path, sizes, label_of)
        anns[int(ann["image_id"])].append(ann)
    categories = list(coco["categories"])
    return CocoSet(root, tuple(classes), images, anns, label_of, categories)


def decode_mask(segmentation: Any, height: int, width: int, where: str = "segmentation") -> np.ndarray:
    """A boolean (height, width) mask of a COCO segmentation (RLE, uncompressed RLE or polygons); ``CocoError``
    naming ``where`` when it is none of them or has another size."""
    try:
        if isinstance(segmentation, list):  # polygons
            rle = mask_utils.merge(mask_utils.frPyObjects(segmentation, height, width))
        elif isinstance(segmentation, dict) and isinstance(segmentation.get("counts"), list):
            rle = mask_utils.frPyObjects(segmentation, height, width)
        elif isinstance(segmentation, dict) and isinstance(segmentation.get("counts"), str | bytes):
            rle = dict(segmentation)
            if isinstance(rle["counts"], str):
                rle["counts"] = rle["counts"].encode("ascii")
        else:
            raise CocoError(f"{where}: expected polygons or an RLE")
        size = [int(v) for v in rle.get("size", (height, width))]
        if size != [height, width]:
            raise CocoError(f"{where}: an RLE of {size[1]}x{size[0]} px on an image of {width}x{height}")
        mask = mask_utils.decode(rle)
    except CocoError:
        raise
    except Exception as e:  # pycocotools raises TypeError, ValueError or its own for malformed input
        raise CocoError(f"{where}: not a readable mask ({type(e).__name__}: {str(e)[:80]})") from None
    return mask.astype(bool)


def load_image(path: Path) -> np.ndarray:
    """An (H, W, 3) uint8 RGB image."""
    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except (FileNotFoundError, UnidentifiedImageError, OSError) as e:
        raise CocoError(f"{path}: not a readable image ({type(e).__name__})") from None


def to_tensor(rgb: np.ndarray) -> torch.Tensor:
    """A (3, H, W) float tensor in [0, 1] of an (H, W, 3) uint8 image."""
    contiguous = np.ascontiguousarray(rgb)
    if not contiguous.flags.writeable:  # an image read by PIL is read-only; torch wants to own writable memory
        contiguous = contiguous.copy()
    return torch.from_numpy(contiguous).permute(2, 0, 1).float().div_(255.0)


class CocoOrgans(torch.utils.data.Dataset):
    """(image, target) pairs of a ``CocoSet`` for torchvision's Mask R-CNN: the image a (3, H, W) float tensor in
    [0, 1]; the target ``boxes`` (N, 4) x0 y0 x1 y1 px, ``labels`` (N,), ``masks`` (N, H, W) uint8. Crowd regions
    and masks under ``min_area_px`` are left out. With ``augment`` (training), ``augment_seed`` and the index decide a
    horizontal flip and a brightness, contrast and colour change, so that a resumed run sees what it would have."""

    def __init__(self, data: CocoSet, augment: bool = False, augment_seed: int = 0, min_area_px: int = 4) -> None:
        self.data = data
        self.augment = augment
        self.augment_seed = augment_seed
        self.min_area_px = min_area_px
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.data.images)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        im = self.data.images[index]
        rgb = load_image(self.data.root / im["file_name"])
        h, w = rgb.shape[:2]
        if (h, w) != (int(im["height"]), int(im["width"])):
            raise CocoError(f"{self.data.root / im['file_name']}: {w}x{h} px, the annotations say {im['width']}x{im['height']}")
        masks, labels = [], []
        for a in self.data.annotations[int(im["id"])]:
            if a.get("iscrowd", 0):
                continue
            m = decode_mask(a["segmentation"], h, w, f"{self.data.root / 'annotations.json'}: annotation {a['id']}")
            if m.sum() < self.min_area_px:
                continue
            masks.append(m)
            labels.append(self.data.label_of[int(a["category_id"])])
        mask_arr = np.stack(masks) if masks else np.zeros((0, h, w), bool)
        if self.augment:
            rng = np.random.default_rng([self.augment_seed, self.epoch, index])
            if rng.uniform() < 0.5:
                rgb, mask_arr = rgb[:, ::-1], mask_arr[:, :, ::-1]
            f = rgb.astype(np.float32)
            mean = f.mean()
            f = (f - mean) * rng.uniform(0.75, 1.3) + mean * rng.uniform(0.75, 1.3)
            f = f * rng.uniform(0.9, 1.1, 3)
            rgb = np.clip(f, 0, 255).astype(np.uint8)
        boxes = np.zeros((len(mask_arr), 4), np.float32)
        for k, m in enumerate(mask_arr):
            ys, xs = np.nonzero(m)
            boxes[k] = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
        target = {"boxes": torch.from_numpy(boxes), "labels": torch.tensor(labels, dtype=torch.int64),
                  "masks": torch.from_numpy(np.ascontiguousarray(mask_arr, dtype=np.uint8))}
        return to_tensor(rgb), target
