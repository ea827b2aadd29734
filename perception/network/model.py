"""Mask R-CNN architectures (torchvision), built without pretrained weights: nothing can be downloaded here.

- ``mobilenet_v3_fpn``: the CPU configuration. A MobileNetV3-Large backbone with a feature pyramid on its
  stride-8, 16 and 32 stages (the stride-8 level keeps 8 mm canes and nodes a few pixels wide at the reduced input
  size), GroupNorm (trained from scratch with a few images a batch, BatchNorm's statistics would be noise), anchors
  from 16 to 128 px with aspect ratios 1:4 to 4:1 (canes and spurs are long and thin), fewer proposals at test
  time than the COCO defaults (a frame shows tens of organs, not hundreds), and a lighter mask head (two 128-channel
  convolutions instead of four of 256, 128 sampled boxes an image instead of 512: the mask head's convolutions
  were two thirds of a training step on this CPU).
- ``resnet50_fpn``: the thesis' network (Mask R-CNN, ResNet-50 FPN, Detectron2's reference), at torchvision's
  defaults but for GroupNorm; for a GPU or a checkpoint trained elsewhere.

Both take RGB in [0, 1] and resize it so its shorter side is ``min_size`` px (longer side at most ``max_size``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from torch import nn
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import mobilenet_backbone, resnet_fpn_backbone
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.ops import MultiScaleRoIAlign

from perception.types import ORGAN_CLASSES

ARCHITECTURES = ("mobilenet_v3_fpn", "resnet50_fpn")


def _group_norm(channels: int) -> nn.Module:
    return nn.GroupNorm(8 if channels % 8 == 0 else 1, channels)


@dataclass(frozen=True)
class ModelSpec:
    """What a checkpoint needs to rebuild its network: the architecture, the classes in label order (label k + 1 is
    ``classes[k]``; 0 is background) and the input size (px)."""

    arch: str = "mobilenet_v3_fpn"
    classes: tuple[str, ...] = ORGAN_CLASSES
    min_size: int = 288
    max_size: int = 512

    def __post_init__(self) -> None:
        if self.arch not in ARCHITECTURES:
            raise ValueError(f"arch: expected one of {', '.join(ARCHITECTURES)}, got {self.arch!r}")
        if not 32 <= self.min_size <= self.max_size:
            raise ValueError(f"min_size, max_size: expected 32 <= min_size <= max_size, got {self.min_size}, {self.max_size}")

    def to_json(self) -> dict:
        d = asdict(self)
        d["classes"] = list(self.classes)
        return d

    @classmethod
    def from_json(cls, d: dict) -> ModelSpec:
        return cls(arch=str(d["arch"]), classes=tuple(str(c) for c in d["classes"]), min_size=int(d["min_size"]),
                   max_size=int(d["max_size"]))


def build_model(spec: ModelSpec) -> MaskRCNN:
    """A freshly initialised Mask R-CNN of ``spec`` (no pretrained weights)."""
    num_classes = len(spec.classes) + 1
    if spec.arch == "resnet50_fpn":
        backbone = resnet_fpn_backbone(backbone_name="resnet50", weights=None, norm_layer=_group_norm, trainable_layers=5)
        return MaskRCNN(backbone, num_classes=num_classes, min_size=spec.min_size, max_size=spec.max_size)
    backbone = mobilenet_backbone(backbone_name="mobilenet_v3_large", weights=None, fpn=True, norm_layer=_group_norm,
                                  trainable_layers=6, returned_layers=[2, 3, 4])
    levels = 4  # three stages and the pooled level
    anchors = AnchorGenerator(sizes=tuple((s,) for s in (16, 32, 64, 128)[:levels]),
                              aspect_ratios=((0.25, 0.5, 1.0, 2.0, 4.0),) * levels)
    names = ["0", "1", "2"]
    return MaskRCNN(backbone, num_classes=None, min_size=spec.min_size, max_size=spec.max_size,
                    rpn_anchor_generator=anchors, box_predictor=FastRCNNPredictor(1024, num_classes),
                    box_roi_pool=MultiScaleRoIAlign(names, 7, 2),
                    mask_roi_pool=MultiScaleRoIAlign(names, 14, 2), mask_head=MaskRCNNHeads(256, [128, 128], 1),
                    mask_predictor=MaskRCNNPredictor(128, 128, num_classes), rpn_pre_nms_top_n_test=500,
                    rpn_post_nms_top_n_test=200, box_detections_per_img=60, box_batch_size_per_image=128)
