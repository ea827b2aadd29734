"""Typed configuration of the oracle segmenter's noise model (calibrated to the thesis' network).

The defaults are the thesis' measured network (Guadagna, Fernandes et al. 2023; thesis Table 4.4 at IoU 0.5 for
recall and precision per class, Table 4.7 for what the false positives are and how confident the network was
about them). What the thesis does not measure is marked as an assumption in the field's description.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from core.config import Strict
from perception.types import ORGAN_CLASSES

FP_SOURCES = ("other_object", "other_organ", "other_node")
FalsePositiveRow = tuple[str, str, float, float]

# Thesis Table 4.7: detected class, true class, count, mean confidence (32 false positives in all).
TABLE_4_7: tuple[FalsePositiveRow, ...] = (
    ("arm", "cane", 1, 0.91),
    ("cane", "other_object", 3, 0.89),
    ("cane", "arm", 2, 0.95),
    ("cane", "other_organ", 2, 0.96),
    ("node", "other_object", 11, 0.97),
    ("node", "arm", 2, 0.99),
    ("node", "other_node", 7, 0.98),
    ("node", "other_organ", 3, 0.99),
    ("spur", "other_organ", 1, 0.99),
)


class PerClass(Strict):
    """One value per organ class (the subclasses hold the defaults, so that generated YAML shows them)."""

    def of(self, class_name: str) -> float:
        return float(getattr(self, class_name))

    @classmethod
    def uniform(cls, value: float) -> PerClass:
        return cls(**dict.fromkeys(ORGAN_CLASSES, value))


def _fraction(default: float, name: str) -> float:
    return Field(default, ge=0.0, le=1.0, description=f"{name} (fraction)")


class Recall(PerClass):
    """Chance a visible organ is detected with IoU >= 0.5 (thesis Table 4.4)."""

    cordon: float = _fraction(0.81, "cordon")
    arm: float = _fraction(0.81, "arm")
    spur: float = _fraction(0.72, "spur")
    cane: float = _fraction(0.68, "cane")
    node: float = _fraction(0.88, "node")


class Precision(PerClass):
    """True detections over all detections of a class (thesis Table 4.4)."""

    cordon: float = _fraction(1.00, "cordon")
    arm: float = _fraction(0.99, "arm")
    spur: float = _fraction(0.99, "spur")
    cane: float = _fraction(0.97, "cane")
    node: float = _fraction(0.96, "node")


class FragmentFraction(PerClass):
    """Share of misses returned as a partial mask (IoU < 0.5) instead of nothing (assumption: not measured)."""

    cordon: float = _fraction(0.5, "cordon")
    arm: float = _fraction(0.5, "arm")
    spur: float = _fraction(0.3, "spur")
    cane: float = _fraction(0.5, "cane")
    node: float = _fraction(0.0, "node: a node is small, it is found or not")


class SegmentationNoiseConfig(Strict):
    """How the oracle segmenter degrades the true masks; the defaults are the thesis' network ('thesis')."""

    recall: Recall = Recall()
    precision: Precision = Precision()
    false_positives: list[FalsePositiveRow] = Field(
        list(TABLE_4_7),
        description="what false positives are: [detected class, true class or other_object / other_organ / "
        "other_node, relative count, mean confidence] (thesis Table 4.7; count: relative weight)",
    )
    score_range: tuple[float, float] = Field(
        (0.70, 1.00), description="confidence of true detections, uniform [min, max]; 0.7: the thesis' threshold"
    )
    fp_score_std: float = Field(
        0.03, ge=0.0, le=0.5, description="std-dev of false-positive confidences around their row's mean (confidence)"
    )
    miss_correlation: float = Field(
        0.5, ge=0.0, le=1.0,
        description="chance that a frame reuses an organ's persistent detection draw, so misses repeat across views "
        "(assumption: the thesis measures single images)",
    )
    fragment_fraction: FragmentFraction = FragmentFraction()
    fragment_size: tuple[float, float] = Field(
        (0.15, 0.45), description="a partial mask covers this fraction of the organ's visible pixels [min, max]"
    )
    boundary_px: int = Field(
        2, ge=0, le=10, description="mask boundaries eroded or dilated by up to this many pixels, never below IoU 0.5 (px)"
    )
    min_visible_px: int = Field(
        20, ge=1, description="organs showing fewer pixels are never detected (annotators did not label them) (px)"
    )
    fp_blob_radius_px: tuple[float, float] = Field(
        (3.0, 8.0), description="radius of a node-like false positive [min, max] (px)"
    )

    @model_validator(mode="after")
    def _check(self) -> SegmentationNoiseConfig:
        for name in ("score_range", "fragment_size", "fp_blob_radius_px"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: lower bound {lo} is above upper bound {hi}")
        lo, hi = self.score_range
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError(f"score_range: expected 0 <= min <= max <= 1, got {[lo, hi]}")
        if self.fragment_size[1] >= 0.5 or self.fragment_size[0] <= 0.0:
            raise ValueError("fragment_size: a partial mask must cover more than 0 and less than half of the organ")
        for k, (det, src, count, conf) in enumerate(self.false_positives):
            where = f"false_positives[{k}]"
            if det not in ORGAN_CLASSES:
                raise ValueError(f"{where}: detected class {det!r} is not one of {', '.join(ORGAN_CLASSES)}")
            if src not in ORGAN_CLASSES and src not in FP_SOURCES:
                raise ValueError(f"{where}: source {src!r} is not an organ class nor one of {', '.join(FP_SOURCES)}")
            if src == det:
                raise ValueError(f"{where}: a {det} detected on a {src} is a true detection, not a false positive")
            if count < 0 or not 0.0 <= conf <= 1.0:
                raise ValueError(f"{where}: expected a count >= 0 and a confidence in [0, 1], got {count}, {conf}")
        return self

    @classmethod
    def preset(cls, name: str) -> SegmentationNoiseConfig:
        """``perfect`` (true masks, score 1), ``thesis`` (Table 4.4 / 4.7), ``light_pruning`` (Table 4.6)."""
        if name == "perfect":
            return cls(recall=Recall.uniform(1.0), precision=Precision.uniform(1.0), false_positives=[],
                       score_range=(1.0, 1.0), fp_score_std=0.0, miss_correlation=0.0,
                       fragment_fraction=FragmentFraction.uniform(0.0), boundary_px=0)
        if name == "thesis":
            return cls()
        if name == "light_pruning":  # the hardest canopy of thesis Table 4.6
            return cls(recall=Recall(cordon=0.55, arm=0.33, spur=0.38, cane=0.56, node=0.76),
                       precision=Precision(cordon=1.0, arm=1.0, spur=0.75, cane=0.95, node=0.86))
        raise ValueError(f"segmentation noise preset: {name!r} is not one of {', '.join(SEGMENTATION_PRESETS)}")


SEGMENTATION_PRESETS = ("perfect", "thesis", "light_pruning")
