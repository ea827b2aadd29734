from __future__ import annotations

import pytest
import yaml
from pydantic import ValidationError

from mission.config import commented_defaults
from perception.config import FusionConfig, PerceptionConfig
from sim_hw.config_oracle import SegmentationNoiseConfig


@pytest.mark.parametrize("model", [PerceptionConfig, SegmentationNoiseConfig])
def test_sections_document_every_parameter_and_round_trip(model) -> None:
    text = commented_defaults(model)
    for line in text.splitlines():
        assert "#" in line, f"parameter without a description: {line!r}"
    assert model.model_validate(yaml.safe_load(text)) == model()


def test_distances_follow_the_voxel_size() -> None:
    cfg = FusionConfig(voxel_size_m=0.002)
    assert cfg.m(cfg.registration.fine_distance_voxels) == pytest.approx(0.002 * cfg.registration.fine_distance_voxels)
    assert FusionConfig().voxel_size_m <= 0.003  # small enough to measure a 7 mm cane


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"view": {"min_depth_m": 0.6, "max_depth_m": 0.5}}, "must be below max_depth_m"),
        ({"registration": {"fine_voxels": 8.0, "coarse_voxels": 4.0}}, "must not exceed coarse_voxels"),
        ({"registration": {"strategy": "all_pairs"}}, "chain_loop"),
        ({"voxel_size_m": 0.0}, "greater than"),
        ({"clustering": {"iou": 0.3}}, "Extra inputs"),
    ],
)
def test_bad_values_are_rejected(data: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        FusionConfig.model_validate(data)
