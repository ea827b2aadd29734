"""Per-view processing of a segmented frame (thesis 5.1.2).

1. overlapping masks of the same class are merged (Mask R-CNN returns duplicates of one organ);
2. masks smaller than ``min_mask_area_px`` are dropped as errors;
3. where masks of different classes overlap, each pixel keeps the mask with the higher score (a mask left with
   fewer than ``min_mask_area_px`` pixels is dropped);
4. mask boundaries are eroded by ``erode_px`` (boundary pixels mix organ and background depth, and the
   D405's flying pixels sit on depth edges, which are mask boundaries);
5. a mask pixel whose depth lies more than ``behind_jump_m`` beyond the lower quartile of its own mask's depths
   within 2 px is dropped (``behind_edges``): a mask drawn a pixel or two past its organ's outline (a network's
   masks are) takes the surface behind it, the spur or the cordon a cane stands in front of, and those points
   would give the cane a tail down its parent;
6. depth is kept only inside the masks and only within the sensor's range (NaN, inf and 0 are no depth).

The result is the list of pixels to back-project, each with its class, score and per-view instance index.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from perception.config import ViewProcessingConfig
from perception.segmenter import check_instances
from perception.types import CLASS_IDS, Instance, RGBDFrame

NO_INSTANCE = -1  # instance index of points whose mask carries no instance identity (a semantic mask)


@dataclass
class ViewInstance:
    """One instance of a processed view: after merging duplicates, before association across views."""

    index: int  # per-view instance index: the value of the ``instance`` attribute of its points
    class_name: str
    score: float
    source_ids: tuple[int, ...]  # ids given by the segmenter to the masks merged into this one
    area_px: int  # pixels it owns after overlap resolution and erosion
    points: int = 0  # of those, pixels with valid depth


@dataclass
class ViewStats:
    """What per-view processing did to one frame (counts)."""

    masks_in: int = 0
    masks_merged: int = 0  # masks absorbed into another of the same class
    masks_small: int = 0  # dropped below min_mask_area_px
    masks_hidden: int = 0  # left below min_mask_area_px by higher-scored masks, or no pixel after erosion
    behind_edge_px: int = 0  # mask pixels dropped as lying behind a neighbour of the same mask (after erosion)
    masked_px: int = 0  # pixels inside a mask after erosion and the behind-edge drop
    depth_missing_px: int = 0  # of those, no depth (0, NaN or inf)
    depth_out_of_range_px: int = 0  # of those, depth outside [min_depth_m, max_depth_m]
    points: int = 0

    def to_json(self) -> dict:
        return dict(self.__dict__)


@dataclass
class ProcessedView:
    """The pixels of one frame that become points, with their labels (all arrays share one length)."""

    index: int  # view index (position of the frame in the scan)
    frame: RGBDFrame
    pixels: np.ndarray  # (M,) int64 flat pixel index v * width + u
    depth_m: np.ndarray  # (M,) float32
    class_id: np.ndarray  # (M,) uint8 (perception.types.CLASS_IDS)
    score: np.ndarray  # (M,) float32
    instance: np.ndarray  # (M,) int32 per-view instance index, NO_INSTANCE for semantic masks
    instances: list[ViewInstance] = field(default_factory=list)
    stats: ViewStats = field(default_factory=ViewStats)

    def __len__(self) -> int:
        return int(len(self.pixels))


@dataclass
class _Mask:
    class_name: str
    score: float
    ids: list[int]
    semantic: bool
    mask: np.ndarray  # (H, W) bool
    box: tuple[int, int, int, int]  # r0, r1, c0, c1 (exclusive ends)

    @property
    def area(self) -> int:
        r0, r1, c0, c1 = self.box
        return int(np.count_nonzero(self.mask[r0:r1, c0:c1]))


def _box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _overlap(a: _Mask, b: _Mask) -> int:
    r0, r1 = max(a.box[0], b.box[0]), min(a.box[1], b.box[1])
    c0, c1 = max(a.box[2], b.box[2]), min(a.box[3], b.box[3])
    if r0 >= r1 or c0 >= c1:
        return 0
    return int(np.count_nonzero(a.mask[r0:r1, c0:c1] & b.mask[r0:r1, c0:c1]))


def merge_same_class(masks: list[_Mask], min_overlap: float) -> tuple[list[_Mask], int]:
    """Merge masks of one class (and kind: instance or semantic) that overlap by ``min_overlap`` of the smaller.

    Merging is transitive (union-find); the merged mask is the union, its score the highest. Returns the masks
    and how many were absorbed.
    """
    n = len(masks)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    areas = [m.area for m in masks]
    for i in range(n):
        for j in range(i + 1, n):
            a, b = masks[i], masks[j]
            if a.class_name != b.class_name or a.semantic != b.semantic:
                continue
            inter = _overlap(a, b)
            if inter and inter >= min_overlap * min(areas[i], areas[j]):
                ri, rj = find(i), find(j)
                if ri != rj:
                    parent[max(ri, rj)] = min(ri, rj)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    out: list[_Mask] = []
    for members in groups.values():
        if len(members) == 1:
            out.append(masks[members[0]])
            continue
        union = np.zeros_like(masks[members[0]].mask)
        for i in members:
            union |= masks[i].mask
        box = _box(union)
        assert box is not None
        ids = [k for i in members for k in masks[i].ids]
        out.append(_Mask(masks[members[0]].class_name, max(masks[i].score for i in members), ids,
                         masks[members[0]].semantic, union, box))
    return out, n - len(out)


def erode_labels(labels: np.ndarray, px: int) -> np.ndarray:
    """Labels with ``px`` pixels peeled off every region boundary (4-neighbourhood); -1 is no label.

    A pixel keeps its label when its four neighbours share it; the image border does not erode.
    """
    lab = labels
    for _ in range(px):
        p = np.pad(lab, 1, mode="edge")
        c = p[1:-1, 1:-1]
        same = (c == p[:-2, 1:-1]) & (c == p[2:, 1:-1]) & (c == p[1:-1, :-2]) & (c == p[1:-1, 2:])
        lab = np.where(same, c, -1)
    return lab


def behind_edges(labels: np.ndarray, depth: np.ndarray, jump_m: float, window_px: int = 2,
                 quantile: float = 0.25) -> np.ndarray:
    """(H, W) bool: labelled pixels whose depth lies more than ``jump_m`` beyond the ``quantile`` of the depths of
    the pixels of the same label within ``window_px`` of them: the far side of a depth edge inside one mask (a
    mask drawn ``window_px`` pixels or so past its organ's outline). A low quantile, not the nearest pixel: a
    flying pixel in front of a mask does not take its neighbours with it. Only pixels within ``window_px`` of a depth
    edge inside a mask (a pixel beyond a same-label 4-neighbour by ``jump_m``) are tested."""
    h, w = labels.shape
    d = np.where(np.isfinite(depth) & (depth > 0.0), depth, np.nan).astype(np.float32)
    pl_, pd = np.pad(labels, 1, constant_values=-1), np.pad(d, 1, constant_values=np.nan)
    edge = np.zeros((h, w), bool)
    with np.errstate(invalid="ignore"):
        for sl in ((slice(None, -2), slice(1, -1)), (slice(2, None), slice(1, -1)),
                   (slice(1, -1), slice(None, -2)), (slice(1, -1), slice(2, None))):
            edge |= (labels >= 0) & (pl_[sl] == labels) & (d - pd[sl] > jump_m)
    out = np.zeros(h * w, bool)
    if not edge.any():
        return out.reshape(h, w)
    # A square dilation, done separably (a maximum filter, zero beyond the border as in binary_dilation): 4x faster.
    near = ndimage.maximum_filter(edge, size=2 * window_px + 1, mode="constant", cval=False) & (labels >= 0) & np.isfinite(d)
    idx = np.flatnonzero(near)
    # The quantile test without sorting each window: the depth at the ``quantile`` of the n same-label depths
    # around a pixel lies more than ``jump_m`` in front of it exactly when more than floor(quantile (n - 1)) of them
    # do. The image is padded by the window (no label, no depth) so that every offset is a plain index.
    W = w + 2 * window_px
    pad_lab = np.pad(labels, window_px, constant_values=-1).reshape(-1)
    pad_d = np.pad(d, window_px, constant_values=np.nan).reshape(-1)
    r, c = np.divmod(idx, w)
    at = (r + window_px) * W + (c + window_px)
    lab, own = pad_lab[at], pad_d[at]
    n = np.zeros(idx.size, np.int32)  # the pixel itself is in its window: at least 1
    nearer = np.zeros(idx.size, np.int32)
    with np.errstate(invalid="ignore"):
        for dr in range(-window_px, window_px + 1):
            for dc in range(-window_px, window_px + 1):
                pos = at + (dr * W + dc)
                dv = pad_d[pos]
                same = (pad_lab[pos] == lab) & np.isfinite(dv)
                n += same
                nearer += same & (own - dv > jump_m)
    out[idx] = nearer > np.floor(quantile * (n - 1)).astype(np.int32)
    return out.reshape(h, w)


def valid_depth(frame: RGBDFrame, cfg: ViewProcessingConfig) -> np.ndarray:
    """(H, W) bool: finite depth inside the sensor's range ``[min_depth_m, max_depth_m]``."""
    d = np.asarray(frame.depth_m, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        return np.isfinite(d) & (d >= cfg.min_depth_m) & (d <= cfg.max_depth_m) & (d > 0.0)


def scene_pixels(frame: RGBDFrame, cfg: ViewProcessingConfig, edge_jump_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices and depths of every pixel with valid depth, away from depth edges (for registration).

    A pixel whose depth differs from one of its four neighbours by more than ``edge_jump_m`` (or that borders a
    pixel without depth) is left out: that is where the D405 puts flying pixels, between the foreground and what
    lies behind it.
    """
    d = np.nan_to_num(np.asarray(frame.depth_m, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    ok = valid_depth(frame, cfg)
    p = np.pad(d, 1, mode="edge")
    for nb in (p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]):
        ok &= np.abs(nb - d) <= edge_jump_m
    pixels = np.flatnonzero(ok.reshape(-1))
    return pixels, d.reshape(-1)[pixels]


def process_view(frame: RGBDFrame, instances: list[Instance], cfg: ViewProcessingConfig | None = None,
                 index: int = 0) -> ProcessedView:
    """The pixels of ``frame`` that become points of the fused cloud (see the module docstring).

    Raises ``ValueError`` when an instance breaks the segmenter contract (mask shape or type, score, duplicate
    id); a frame without masks or without valid depth gives an empty view, not an error.
    """
    cfg = cfg or ViewProcessingConfig()
    check_instances(frame, instances, where=f"view {index} instances")
    h, w = frame.intrinsics.height, frame.intrinsics.width
    stats = ViewStats(masks_in=len(instances))
    masks: list[_Mask] = []
    for inst in instances:
        box = _box(inst.mask)
        if box is None:
            stats.masks_small += 1
            continue
        masks.append(_Mask(inst.class_name, float(inst.score), [int(inst.id)], inst.id < 0, inst.mask, box))
    masks, stats.masks_merged = merge_same_class(masks, cfg.merge_overlap)
    kept = [m for m in masks if m.area >= max(cfg.min_mask_area_px, 1)]
    stats.masks_small += len(masks) - len(kept)

    # Overlap resolution: paint in ascending score so that the highest score ends on top.
    labels = np.full((h, w), -1, np.int32)
    order = sorted(range(len(kept)), key=lambda i: (kept[i].score, -i))
    for i in order:
        r0, r1, c0, c1 = kept[i].box
        crop = labels[r0:r1, c0:c1]
        crop[kept[i].mask[r0:r1, c0:c1]] = i
    # A mask that shows less than the area threshold once higher scores have painted over it is dropped too;
    # erosion then trims what is left (small masks keep their core, so small nodes survive it).
    painted = np.bincount(labels[labels >= 0], minlength=len(kept))
    visible = painted >= max(cfg.min_mask_area_px, 1)
    if not np.all(visible):
        labels = np.where((labels >= 0) & ~visible[np.maximum(labels, 0)], -1, labels)
    if cfg.erode_px > 0:
        labels = erode_labels(labels, cfg.erode_px)
    depth_img = np.asarray(frame.depth_m, dtype=np.float32)
    if cfg.behind_jump_m > 0.0:
        behind = behind_edges(labels, depth_img, cfg.behind_jump_m)
        stats.behind_edge_px = int(np.count_nonzero(behind))
        labels = np.where(behind, -1, labels)

    flat = labels.reshape(-1)
    inside = np.flatnonzero(flat >= 0)
    lab_in = flat[inside]
    area = np.bincount(lab_in, minlength=len(kept))
    area_ok = visible & (area > 0)
    stats.masks_hidden = int(np.count_nonzero(~area_ok))
    stats.masked_px = int(inside.size)

    depth = depth_img.reshape(-1)[inside]
    finite = np.isfinite(depth) & (depth > 0.0)
    in_range = finite & (depth >= cfg.min_depth_m) & (depth <= cfg.max_depth_m)
    stats.depth_missing_px = int(np.count_nonzero(~finite))
    stats.depth_out_of_range_px = int(np.count_nonzero(finite & ~in_range))
    pixels, depth, lab = inside[in_range].astype(np.int64), depth[in_range], lab_in[in_range]

    # Per-view instance table: surviving instance masks in order; semantic masks map to NO_INSTANCE.
    view_index = np.full(len(kept), NO_INSTANCE, np.int32)
    view_instances: list[ViewInstance] = []
    points = np.bincount(lab, minlength=len(kept))
    for i, m in enumerate(kept):
        if not area_ok[i] or m.semantic:
            continue
        view_index[i] = len(view_instances)
        view_instances.append(ViewInstance(len(view_instances), m.class_name, m.score, tuple(m.ids), int(area[i]),
                                           int(points[i])))
    class_of = np.array([CLASS_IDS[m.class_name] for m in kept], np.uint8)
    score_of = np.array([m.score for m in kept], np.float32)
    stats.points = int(pixels.size)
    return ProcessedView(index, frame, pixels, depth, class_of[lab], score_of[lab], view_index[lab], view_instances,
                         stats)
