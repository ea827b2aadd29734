"""The oracle segmenter: the renderer's true instance masks, degraded like the thesis' network.

For each organ visible in a frame (at least ``min_visible_px`` pixels in ``frame.extras['instance_ids']``):

- it is detected with probability ``recall[class]`` (thesis Table 4.4). The draw is an organ's persistent draw
  with probability ``miss_correlation`` and a fresh one otherwise, so an organ the network finds hard is missed
  in several views, not independently in each; the per-frame recall stays exactly ``recall``;
- a detected organ's mask is eroded or dilated by up to ``boundary_px`` pixels (never so much that its IoU with
  the truth falls below 0.5: it stays a true positive), with a confidence drawn from ``score_range``;
- a missed organ is either absent or, with probability ``fragment_fraction[class]``, returned as a partial mask
  (a contiguous piece along its length with IoU < 0.5, which the thesis counts as a false negative);
- false positives of class c come at the rate that gives ``precision[c]``: Poisson with mean
  ``TP_c * (1 - p_c) / p_c`` per frame. What each one sits on follows Table 4.7 (a cane labelled arm, a node
  blob on an arm or on a spur's blind bud, a node or a cane on background objects ...), with the mean
  confidence of its row; when the row's source is not in view, the false positive goes on the background;
- instance ids are random and change from frame to frame, as a network's do.

Everything is seeded. A frame's draws come from the stream of its camera pose (``frame.T_base_camera``, rounded:
``sim_hw.pose_streams``), so the same view gets the same instances whatever frames came before it (a follow-up
scan added in one region leaves the other regions' segmentation as it was); a view taken again at the same pose
gets fresh draws. The persistent draws are keyed by organ id, so use one segmenter per vine (or call ``reset``
with a new seed for a new vine).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from perception.segmenter import Segmenter, SegmenterError
from perception.types import CLASS_IDS, ORGAN_CLASSES, Instance, RGBDFrame
from sim_hw.config_oracle import SegmentationNoiseConfig
from sim_hw.pose_streams import PoseStreams

CLASS_NAMES = {v: k for k, v in CLASS_IDS.items()}
_CROSS = ndimage.generate_binary_structure(2, 1)


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b)) / union if union else 0.0


class OracleSegmenter(Segmenter):
    """Reads the true ids the simulated camera puts in ``frame.extras`` and degrades them (see module docstring)."""

    def __init__(self, noise: SegmentationNoiseConfig | str | None = None, seed: int = 0) -> None:
        if isinstance(noise, str):
            noise = SegmentationNoiseConfig.preset(noise)
        self.noise = noise or SegmentationNoiseConfig()
        self.seed = int(seed)
        self.frames = 0
        self._streams = PoseStreams(self.seed, 0x5E9)
        self._persistent: dict[int, float] = {}
        self._fp_rows: dict[str, list[tuple[str, float, float]]] = {}
        for det, src, count, conf in self.noise.false_positives:
            self._fp_rows.setdefault(det, []).append((src, float(count), float(conf)))

    def reset(self, seed: int | None = None) -> None:
        """Forget the persistent draws and the views seen (for a new vine)."""
        if seed is not None:
            self.seed = int(seed)
        self.frames = 0
        self._streams.reset(self.seed)
        self._persistent.clear()

    # ------------------------------------------------------------------ helpers
    def _persistent_draw(self, organ: int) -> float:
        if organ not in self._persistent:
            self._persistent[organ] = float(np.random.default_rng([self.seed, 0x5E6, organ]).uniform())
        return self._persistent[organ]

    def _score(self, rng: np.random.Generator) -> float:
        lo, hi = self.noise.score_range
        return float(rng.uniform(lo, hi)) if hi > lo else float(hi)

    def _boundary(self, truth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        b = self.noise.boundary_px
        k = int(rng.integers(-b, b + 1)) if b else 0
        if k == 0:
            return truth
        rows, cols = np.flatnonzero(truth.any(axis=1)), np.flatnonzero(truth.any(axis=0))
        h, w = truth.shape
        r0, r1 = max(0, rows[0] - b - 1), min(h, rows[-1] + b + 2)
        c0, c1 = max(0, cols[0] - b - 1), min(w, cols[-1] + b + 2)
        crop = truth[r0:r1, c0:c1]
        while k != 0:
            if k > 0:
                m = ndimage.binary_dilation(crop, structure=_CROSS, iterations=k)
            else:
                m = ndimage.binary_erosion(crop, structure=_CROSS, iterations=-k, border_value=1)
            if m.any() and mask_iou(m, crop) >= 0.5:
                out = np.zeros_like(truth)
                out[r0:r1, c0:c1] = m
                return out
            k -= int(np.sign(k))
        return truth

    def _fragment(self, truth: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        rr, cc = np.nonzero(truth)
        if rr.size < 4:
            return None
        xy = np.column_stack([rr, cc]).astype(float)
        xy -= xy.mean(axis=0)
        _, _, vt = np.linalg.svd(xy, full_matrices=False)
        proj = xy @ vt[0]
        f = float(rng.uniform(*self.noise.fragment_size))
        start = float(rng.uniform(0.0, 1.0 - f))
        lo, hi = np.quantile(proj, [start, start + f])
        keep = (proj >= lo) & (proj <= hi)
        if not keep.any() or keep.sum() * 2 >= rr.size:
            return None
        m = np.zeros_like(truth)
        m[rr[keep], cc[keep]] = True
        return m

    def _blob(self, allowed: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        rr, cc = np.nonzero(allowed)
        if rr.size == 0:
            return None
        i = int(rng.integers(rr.size))
        r = float(rng.uniform(*self.noise.fp_blob_radius_px))
        h, w = allowed.shape
        r0, r1 = max(0, int(rr[i] - r) - 1), min(h, int(rr[i] + r) + 2)
        c0, c1 = max(0, int(cc[i] - r) - 1), min(w, int(cc[i] + r) + 2)
        yy, xx = np.mgrid[r0:r1, c0:c1]
        m = np.zeros_like(allowed)
        m[r0:r1, c0:c1] = ((yy - rr[i]) ** 2 + (xx - cc[i]) ** 2 <= r * r) & allowed[r0:r1, c0:c1]
        return m if m.any() else None

    def _strip(self, allowed: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        """A thin elongated false positive (a cane on a wire, a post edge ...) clipped to ``allowed``."""
        rr, cc = np.nonzero(allowed)
        if rr.size == 0:
            return None
        i = int(rng.integers(rr.size))
        length, width = float(rng.uniform(40, 120)), float(rng.uniform(3, 8))
        a = float(rng.uniform(0, np.pi))
        d = np.array([np.sin(a), np.cos(a)])
        h, w = allowed.shape
        half = length / 2 + width
        r0, r1 = max(0, int(rr[i] - half)), min(h, int(rr[i] + half) + 1)
        c0, c1 = max(0, int(cc[i] - half)), min(w, int(cc[i] + half) + 1)
        yy, xx = np.mgrid[r0:r1, c0:c1]
        along = (yy - rr[i]) * d[0] + (xx - cc[i]) * d[1]
        across = -(yy - rr[i]) * d[1] + (xx - cc[i]) * d[0]
        m = np.zeros_like(allowed)
        m[r0:r1, c0:c1] = (np.abs(along) <= length / 2) & (np.abs(across) <= width / 2) & allowed[r0:r1, c0:c1]
        return m if m.any() else None

    def _false_positive(self, det: str, visible: dict[int, str], ids: np.ndarray,
                        rng: np.random.Generator) -> tuple[np.ndarray, float] | None:
        rows = self._fp_rows.get(det, [])
        weights = np.array([c for _, c, _ in rows], float)
        if not rows or weights.sum() <= 0:
            return None
        src, _, conf = rows[int(rng.choice(len(rows), p=weights / weights.sum()))]
        explicit = {s for s, _, _ in rows if s in ORGAN_CLASSES}
        if src in ORGAN_CLASSES:
            pool = [o for o, c in visible.items() if c == src]
        elif src == "other_node":  # blind buds at the base of spurs (and arms)
            pool = [o for o, c in visible.items() if c in ("spur", "arm")]
        elif src == "other_organ":
            pool = [o for o, c in visible.items() if c != det and c not in explicit] or [
                o for o, c in visible.items() if c != det]
        else:
            pool = []
        if pool:
            organ = pool[int(rng.integers(len(pool)))]
            allowed = ids == organ
            if det == "node":
                mask = self._blob(allowed, rng)
            elif rng.uniform() < 0.5:  # part of the organ, or all of it
                mask = self._fragment(allowed, rng)
            else:
                mask = allowed
        else:  # other objects: the wire, posts, the ground, the sky
            background = ids == 0
            mask = self._blob(background, rng) if det == "node" else self._strip(background, rng)
        if mask is None:
            return None
        score = float(np.clip(rng.normal(conf, self.noise.fp_score_std), self.noise.score_range[0], 1.0))
        return mask, score

    # ------------------------------------------------------------------ interface
    def segment(self, frame: RGBDFrame) -> list[Instance]:
        ids = frame.extras.get("instance_ids")
        classes = frame.extras.get("class_ids")
        if ids is None or classes is None:
            raise SegmenterError("oracle segmenter: the frame carries no true ids (extras 'instance_ids', 'class_ids'); "
                                 "it only works on frames of the simulated camera")
        ids = np.asarray(ids)
        classes = np.asarray(classes)
        shape = (frame.intrinsics.height, frame.intrinsics.width)
        if ids.shape != shape or classes.shape != shape:
            raise SegmenterError(f"oracle segmenter: true id images of shape {ids.shape}, expected {shape}")
        rng = self._streams.next(frame.T_base_camera)
        self.frames += 1
        nz = ids.reshape(-1) > 0
        organ_ids, first, counts = np.unique(ids.reshape(-1)[nz], return_index=True, return_counts=True)
        organ_class = classes.reshape(-1)[nz][first]
        visible = {int(o): CLASS_NAMES[int(c)] for o, c, n in zip(organ_ids, organ_class, counts, strict=True)
                   if n >= self.noise.min_visible_px and int(c) in CLASS_NAMES}
        found: list[tuple[str, np.ndarray, float]] = []
        tp = dict.fromkeys(ORGAN_CLASSES, 0)
        for organ, cls in visible.items():
            truth = ids == organ
            u = self._persistent_draw(organ) if rng.uniform() < self.noise.miss_correlation else float(rng.uniform())
            if u < self.noise.recall.of(cls):
                found.append((cls, self._boundary(truth, rng), self._score(rng)))
                tp[cls] += 1
            elif rng.uniform() < self.noise.fragment_fraction.of(cls):
                frag = self._fragment(truth, rng)
                if frag is not None:
                    found.append((cls, frag, self._score(rng)))
        for cls in ORGAN_CLASSES:
            p = self.noise.precision.of(cls)
            if p >= 1.0 or tp[cls] == 0:
                continue
            for _ in range(int(rng.poisson(tp[cls] * (1.0 - p) / max(p, 1e-6)))):
                fp = self._false_positive(cls, visible, ids, rng)
                if fp is not None:
                    found.append((cls, fp[0], fp[1]))
        order = rng.permutation(len(found))
        new_ids: np.ndarray | list[int] = rng.choice(1_000_000, size=len(found), replace=False) + 1 if found else []
        return [Instance(found[i][0], found[i][1], found[i][2], int(new_ids[k])) for k, i in enumerate(order)]
