from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from perception.segmenter import SegmenterError
from perception.types import CLASS_IDS, ORGAN_CLASSES, CameraIntrinsics, RGBDFrame
from sim_hw.config_oracle import TABLE_4_7, FragmentFraction, Precision, SegmentationNoiseConfig
from sim_hw.oracle_segmenter import OracleSegmenter, mask_iou

K = CameraIntrinsics.from_hfov(640, 480, 87.0)
CELL = (24, 32)  # one organ per grid cell: 20 x 16 = 320 organs a frame


def grid_frame(rng: np.random.Generator, id_base: int, tiny: int = 0) -> RGBDFrame:
    """Synthetic truth: rectangles of random class on a grid (plus ``tiny`` organs below min_visible_px)."""
    ids = np.zeros((K.height, K.width), np.uint16)
    cls = np.zeros((K.height, K.width), np.uint8)
    n = 0
    for r in range(0, K.height - CELL[0] + 1, CELL[0]):
        for c in range(0, K.width - CELL[1] + 1, CELL[1]):
            n += 1
            k = ORGAN_CLASSES[int(rng.integers(len(ORGAN_CLASSES)))]
            h, w = (3, 3) if n <= tiny else (int(rng.integers(8, 16)), int(rng.integers(12, 26)))
            ids[r + 2:r + 2 + h, c + 2:c + 2 + w] = id_base + n
            cls[r + 2:r + 2 + h, c + 2:c + 2 + w] = CLASS_IDS[k]
    return RGBDFrame(np.zeros((K.height, K.width, 3), np.uint8), np.full((K.height, K.width), 0.3, np.float32), K,
                     np.eye(4), 0.0, extras={"instance_ids": ids, "class_ids": cls})


def measure(frames: list[RGBDFrame], seg: OracleSegmenter, min_px: int = 20) -> dict[str, dict[str, float]]:
    """Thesis criteria: TP at IoU >= 0.5 (one-to-one), FP = no overlap with a true organ of the class."""
    tp = dict.fromkeys(ORGAN_CLASSES, 0)
    fp = dict.fromkeys(ORGAN_CLASSES, 0)
    n = dict.fromkeys(ORGAN_CLASSES, 0)
    for f in frames:
        ids, cls = f.extras["instance_ids"], f.extras["class_ids"]
        organs, first, counts = np.unique(ids, return_index=True, return_counts=True)
        truth = {int(o): ORGAN_CLASSES[int(cls.reshape(-1)[i]) - 1] for o, i, c in zip(organs, first, counts, strict=True)
                 if o and c >= min_px}
        for c in truth.values():
            n[c] += 1
        matched: set[int] = set()
        for inst in seg.segment(f):
            under = np.unique(ids[inst.mask])
            same = [int(o) for o in under if int(o) in truth and truth[int(o)] == inst.class_name]
            best = max(same, key=lambda o: mask_iou(ids == o, inst.mask), default=None)
            if best is not None and best not in matched and mask_iou(ids == best, inst.mask) >= 0.5:
                matched.add(best)
                tp[inst.class_name] += 1
            elif not same:
                fp[inst.class_name] += 1
    return {c: {"recall": tp[c] / max(n[c], 1), "precision": tp[c] / max(tp[c] + fp[c], 1), "n": n[c]}
            for c in ORGAN_CLASSES}


def test_thesis_noise_reproduces_table_4_4() -> None:
    rng = np.random.default_rng(0)
    frames = [grid_frame(rng, 1000 * k) for k in range(8)]
    noise = SegmentationNoiseConfig()
    got = measure(frames, OracleSegmenter(noise, seed=1))
    for c in ORGAN_CLASSES:
        assert got[c]["n"] > 400
        assert got[c]["recall"] == pytest.approx(noise.recall.of(c), abs=0.05), (c, got[c])
        assert got[c]["precision"] == pytest.approx(noise.precision.of(c), abs=0.02), (c, got[c])
    assert got["cordon"]["precision"] == 1.0  # Table 4.7 has no false cordon


def test_perfect_preset_returns_the_true_masks() -> None:
    rng = np.random.default_rng(1)
    f = grid_frame(rng, 0, tiny=5)
    seg = OracleSegmenter("perfect", seed=0)
    out = seg.segment(f)
    ids = f.extras["instance_ids"]
    assert len(out) == len(np.unique(ids)) - 1 - 5  # background and the five tiny organs are not returned
    for inst in out:
        organ = np.unique(ids[inst.mask])
        assert len(organ) == 1 and np.array_equal(ids == organ[0], inst.mask) and inst.score == 1.0
    again = seg.segment(f)
    assert {i.id for i in out} != {i.id for i in again}  # ids change from frame to frame


def test_noise_is_seeded_and_boundaries_stay_true_positives() -> None:
    f = grid_frame(np.random.default_rng(2), 0)
    a, b = OracleSegmenter("thesis", seed=7), OracleSegmenter("thesis", seed=7)
    out_a, out_b = a.segment(f), b.segment(f)
    assert [(i.class_name, i.id, i.score) for i in out_a] == [(i.class_name, i.id, i.score) for i in out_b]
    assert all(np.array_equal(x.mask, y.mask) for x, y in zip(out_a, out_b, strict=True))
    c = OracleSegmenter("thesis", seed=8).segment(f)
    assert [i.id for i in c] != [i.id for i in out_a]
    a.reset(8)  # a new vine: the same as a fresh segmenter with that seed
    assert [(i.class_name, i.id) for i in a.segment(f)] == [(i.class_name, i.id) for i in c]
    ids = f.extras["instance_ids"]
    changed = 0
    noise = SegmentationNoiseConfig(fragment_fraction=FragmentFraction.uniform(0.0), false_positives=[])
    for inst in OracleSegmenter(noise, seed=3).segment(f):
        organ = np.bincount(ids[inst.mask]).argmax()
        iou = mask_iou(ids == organ, inst.mask)
        assert iou >= 0.5
        changed += iou < 1.0
    assert changed > 50  # boundaries were eroded or dilated


def test_miss_correlation_makes_misses_repeat_across_views() -> None:
    f = grid_frame(np.random.default_rng(3), 0)
    ids = f.extras["instance_ids"]
    for corr, expect_all_or_none in ((1.0, True), (0.0, False)):
        noise = SegmentationNoiseConfig(miss_correlation=corr, fragment_fraction=FragmentFraction.uniform(0.0),
                                        false_positives=[], precision=Precision.uniform(1.0))
        seg = OracleSegmenter(noise, seed=4)
        seen = np.zeros(int(ids.max()) + 1, int)
        for _ in range(6):
            for inst in seg.segment(f):
                seen[np.bincount(ids[inst.mask]).argmax()] += 1
        organs = np.unique(ids[ids > 0])
        all_or_none = np.all(np.isin(seen[organs], [0, 6]))
        assert all_or_none == expect_all_or_none


def test_false_positives_sit_where_table_4_7_puts_them() -> None:
    f = grid_frame(np.random.default_rng(5), 0)
    ids, cls = f.extras["instance_ids"], f.extras["class_ids"]
    noise = SegmentationNoiseConfig(precision=Precision(cordon=1, arm=1, spur=1, cane=1, node=0.5),
                                    false_positives=[("node", "other_object", 1, 0.97)])
    fps = [i for i in OracleSegmenter(noise, seed=5).segment(f) if not np.any(ids[i.mask])]
    assert len(fps) > 20 and all(i.class_name == "node" for i in fps)
    noise = SegmentationNoiseConfig(precision=Precision(cordon=1, arm=1, spur=1, cane=0.5, node=1),
                                    false_positives=[("cane", "arm", 1, 0.95)])
    on_arms = [i for i in OracleSegmenter(noise, seed=6).segment(f) if i.class_name == "cane"
               and set(np.unique(cls[i.mask])) == {CLASS_IDS["arm"]}]
    assert len(on_arms) > 10 and all(0.7 <= i.score <= 1.0 for i in on_arms)


def test_frames_without_truth_and_bad_config_are_errors() -> None:
    f = RGBDFrame(np.zeros((48, 64, 3), np.uint8), np.zeros((48, 64), np.float32),
                  CameraIntrinsics.from_hfov(64, 48, 87.0), np.eye(4), 0.0)
    with pytest.raises(SegmenterError, match="no true ids"):
        OracleSegmenter().segment(f)
    with pytest.raises(ValidationError, match="not one of"):
        SegmentationNoiseConfig(false_positives=[("twig", "cane", 1, 0.9)])
    with pytest.raises(ValidationError, match="true detection"):
        SegmentationNoiseConfig(false_positives=[("cane", "cane", 1, 0.9)])
    with pytest.raises(ValidationError, match="less than half"):
        SegmentationNoiseConfig(fragment_size=(0.2, 0.6))
    with pytest.raises(ValueError, match="not one of"):
        SegmentationNoiseConfig.preset("excellent")
    assert len(TABLE_4_7) == 9 and sum(r[2] for r in TABLE_4_7) == 32  # the 32 false positives of the thesis
