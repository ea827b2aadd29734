"""Scoring the organ network on a COCO folder (``vineprune seg eval``).

Two sets of figures, both the thesis' own:

- **COCO** (pycocotools' ``COCOeval``, Table 3.2): mask and box AP over IoU 0.50:0.95, AP50, and the mask AP of
  each class, from every detection the network keeps (score 0.05 and up);
- **organs** (Tables 4.3-4.4): at IoU ``iou`` and confidence ``score_threshold`` (0.5 and 0.7 in the thesis), the
  detections of each image matched to its organs greedily, highest score first, by mask IoU within one class: a
  matched organ is found (recall), a detection matching none is false (precision), overall and per class.
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from perception.network.checkpoint import Checkpoint
from perception.network.coco import decode_mask, load_image, read_coco
from perception.network.segmenter import predict


def _rle(mask: np.ndarray) -> dict:
    rle = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    rle["counts"] = rle["counts"].decode("ascii")
    return rle


def _rates(tp: int, fp: int, fn: int) -> dict[str, float | int | None]:
    recall = tp / (tp + fn) if tp + fn else None
    precision = tp / (tp + fp) if tp + fp else None
    f1 = (2 * recall * precision / (recall + precision)) if recall and precision else (0.0 if tp + fn and tp + fp else None)
    return {"recall": None if recall is None else round(recall, 4), "precision": None if precision is None else round(precision, 4),
            "f1": None if f1 is None else round(f1, 4), "organs": tp + fn, "detections": tp + fp, "found": tp}


def match_organs(pred_masks: list[np.ndarray], pred_labels: list[int], pred_scores: list[float],
                 gt_masks: list[np.ndarray], gt_labels: list[int], iou: float) -> tuple[list[bool], list[bool]]:
    """(which detections match an organ, which organs are matched): greedy by score, one class at a time."""
    order = np.argsort(-np.asarray(pred_scores, float), kind="stable")
    matched_gt = [False] * len(gt_masks)
    hit = [False] * len(pred_masks)
    gt_rles = [mask_utils.encode(np.asfortranarray(m.astype(np.uint8))) for m in gt_masks]
    for k in order:
        cands = [j for j in range(len(gt_masks)) if not matched_gt[j] and gt_labels[j] == pred_labels[k]]
        if not cands:
            continue
        d = mask_utils.encode(np.asfortranarray(pred_masks[k].astype(np.uint8)))
        ious = mask_utils.iou([d], [gt_rles[j] for j in cands], [0] * len(cands))[0]
        best = int(np.argmax(ious))
        if ious[best] >= iou:
            matched_gt[cands[best]] = True
            hit[k] = True
    return hit, matched_gt


def evaluate(checkpoint: Checkpoint, data_dir: str | Path, score_threshold: float = 0.7, iou: float = 0.5,
             limit: int | None = None, device: str = "cpu",
             progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """The COCO and organ-level figures of ``checkpoint`` on the COCO folder ``data_dir`` (its first ``limit``
    images when given), and the median seconds a frame."""
    spec = checkpoint.spec
    data = read_coco(data_dir, spec.classes)
    images = data.images[:limit] if limit else data.images
    cat_of = data.category_of
    results: list[dict] = []
    counts = {c: [0, 0, 0] for c in spec.classes}  # tp, fp, fn
    seconds = []
    for n, im in enumerate(images, 1):
        rgb = load_image(data.root / im["file_name"])
        h, w = rgb.shape[:2]
        t = time.perf_counter()
        det = predict(checkpoint.model, rgb, device, min_score=min(0.05, score_threshold))
        seconds.append(time.perf_counter() - t)
        masks = det["masks"] > 0.5
        for k in range(len(det["scores"])):
            if int(det["labels"][k]) not in cat_of:  # a class the set has no category for: false in the organ figures
                continue
            x0, y0, x1, y1 = (float(v) for v in det["boxes"][k])
            results.append({"image_id": im["id"], "category_id": cat_of[int(det["labels"][k])], "score": float(det["scores"][k]),
                            "segmentation": _rle(masks[k]), "bbox": [x0, y0, x1 - x0, y1 - y0]})
        keep = [k for k in range(len(det["scores"])) if det["scores"][k] >= score_threshold and masks[k].any()]
        gts = [a for a in data.annotations[int(im["id"])] if not a.get("iscrowd", 0)]
        gt_masks = [decode_mask(a["segmentation"], h, w, f"annotation {a['id']}") for a in gts]
        gt_labels = [data.label_of[int(a["category_id"])] for a in gts]
        hit, found = match_organs([masks[k] for k in keep], [int(det["labels"][k]) for k in keep],
                                  [float(det["scores"][k]) for k in keep], gt_masks, gt_labels, iou)
        for k, ok in zip(keep, hit, strict=True):
            counts[spec.classes[int(det["labels"][k]) - 1]][0 if ok else 1] += 1
        for label, ok in zip(gt_labels, found, strict=True):
            if not ok:
                counts[spec.classes[label - 1]][2] += 1
        if progress is not None:
            progress(n, len(images))
    coco_figures = _coco_figures(data.to_coco(), results, [int(im["id"]) for im in images], spec.classes, cat_of)
    total = np.sum([v for v in counts.values()], axis=0)
    return {
        "images": len(images), "score_threshold": score_threshold, "iou": iou, **coco_figures,
        "organs": _rates(int(total[0]), int(total[1]), int(total[2])),
        "organs_per_class": {c: _rates(*v) for c, v in counts.items()},
        "frame_s_median": round(float(np.median(seconds)), 4) if seconds else None,
        "arch": spec.arch, "input": [spec.min_size, spec.max_size],
    }


def _coco_figures(annotations: dict[str, Any], results: list[dict], image_ids: list[int], classes: tuple[str, ...],
                  cat_of: dict[int, int]) -> dict[str, Any]:
    """Mask and box AP, AP50 and per-class mask AP by pycocotools (0 where the network found nothing; a class the
    set has no organ of: None)."""
    with contextlib.redirect_stdout(io.StringIO()):  # pycocotools prints its progress and tables
        gt = COCO()
        gt.dataset = annotations
        gt.createIndex()
        if not results:
            present = {classes[label - 1] for label, cat in cat_of.items() if gt.getAnnIds(catIds=[cat], imgIds=image_ids)}
            return {"mask_ap": 0.0, "mask_ap50": 0.0, "box_ap": 0.0, "box_ap50": 0.0,
                    "mask_ap_per_class": {c: (0.0 if c in present else None) for c in classes}}
        dt = gt.loadRes(results)
        out: dict[str, Any] = {}
        for kind in ("segm", "bbox"):
            ev = COCOeval(gt, dt, kind)
            ev.params.imgIds = image_ids
            ev.evaluate()
            ev.accumulate()
            ev.summarize()
            name = "mask" if kind == "segm" else "box"
            out[f"{name}_ap"] = round(max(float(ev.stats[0]), 0.0), 4)
            out[f"{name}_ap50"] = round(max(float(ev.stats[1]), 0.0), 4)
            if kind == "segm":
                prec = ev.eval["precision"]  # T, R, K, A, M
                per: dict[str, float | None] = dict.fromkeys(classes)
                label_of = {c: lb for lb, c in cat_of.items()}
                for k, cat in enumerate(ev.params.catIds):
                    p = prec[:, :, k, 0, -1]
                    per[classes[label_of[cat] - 1]] = round(float(p[p > -1].mean()), 4) if (p > -1).any() else None
                out["mask_ap_per_class"] = per
    return out
