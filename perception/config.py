"""Typed configuration of multi-view fusion (section ``perception.fusion`` once composed into the root config).

Every distance threshold is a multiple of one scale, ``voxel_size_m`` (architecture convention 7): change the
voxel and the registration, merging and clustering distances follow. The defaults are the ones measured in
``docs/fusion.md``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from core.config import Strict


class ViewProcessingConfig(Strict):
    """Per-view processing of the segmenter's masks and the depth image (thesis 5.1.2)."""

    merge_overlap: float = Field(
        0.5, gt=0.0, le=1.0,
        description="same-class masks overlapping by this fraction of the smaller one are merged into one (fraction)",
    )
    min_mask_area_px: int = Field(20, ge=0, description="masks smaller than this after merging are dropped (px)")
    erode_px: int = Field(
        1, ge=0, le=10,
        description="pixels peeled off every mask boundary before back-projection: drops mixed and flying pixels (px)",
    )
    min_depth_m: float = Field(0.07, ge=0.0, le=1.0, description="closest depth kept; the D405 starts at 7 cm (m)")
    max_depth_m: float = Field(0.50, gt=0.0, le=10.0, description="farthest depth kept; the D405 ends at 50 cm (m)")
    behind_jump_m: float = Field(
        0.01, ge=0.0, le=0.5,
        description="a mask pixel whose depth lies this much beyond the lower quartile of its own mask's depths within "
        "2 px is dropped: a mask drawn past its organ's outline takes what lies behind it (0: off) (m)",
    )

    @model_validator(mode="after")
    def _range(self) -> ViewProcessingConfig:
        if self.min_depth_m >= self.max_depth_m:
            raise ValueError(f"min_depth_m ({self.min_depth_m}) must be below max_depth_m ({self.max_depth_m})")
        return self


class RegistrationConfig(Strict):
    """ICP between views and pose-graph optimisation (thesis 5.1.3); distances in voxels."""

    strategy: Literal["chain_loop", "pairwise"] = Field(
        "chain_loop",
        description="chain_loop: ICP between consecutive accepted views plus one loop closure (O(n)); "
        "pairwise: every pair, as in Open3D's multiway tutorial (O(n^2))",
    )
    min_fitness: float = Field(
        0.5, ge=0.0, le=1.0, description="a view joins the pose graph only if ICP overlaps this fraction of its points (fraction)"
    )
    points: Literal["scene", "masked"] = Field(
        "scene",
        description="scene: register on every valid depth pixel in range (geometry does not depend on what the "
        "segmenter found); masked: only on the segmented points, as the thesis did",
    )
    edge_jump_voxels: float = Field(
        4.0, gt=0.0, le=1000.0,
        description="scene points: pixels with a depth step larger than this to a neighbour are left out (voxels)",
    )
    min_points: int = Field(50, ge=3, description="views with fewer fine registration points are rejected (points)")
    coarse_voxels: float = Field(6.0, gt=0.0, le=50.0, description="voxel of the coarse ICP stage (voxels)")
    coarse_distance_voxels: float = Field(
        8.0, gt=0.0, le=100.0, description="max correspondence distance of the coarse ICP stage (voxels)"
    )
    fine_voxels: float = Field(3.0, gt=0.0, le=50.0, description="voxel of the fine ICP stage (voxels)")
    fine_distance_voxels: float = Field(
        3.0, gt=0.0, le=100.0, description="max correspondence distance of the fine stage, also that of fitness (voxels)"
    )
    normal_radius_factor: float = Field(
        2.0, gt=0.0, le=20.0, description="radius of the normal estimate, in voxels of its ICP stage (factor)"
    )
    normal_max_nn: int = Field(30, ge=3, le=200, description="most neighbours used for one normal (points)")
    coarse_iterations: int = Field(20, ge=1, le=500, description="most ICP iterations at the coarse stage (iterations)")
    fine_iterations: int = Field(15, ge=1, le=500, description="most ICP iterations at the fine stage (iterations)")
    loop_closure: bool = Field(True, description="close the chain with an edge from the last accepted view to the first (on / off)")
    edge_prune_threshold: float = Field(
        0.25, ge=0.0, le=1.0, description="line-process weight below which Open3D prunes an uncertain edge (weight, 0-1)"
    )
    max_correction_voxels: float = Field(
        8.0, gt=0.0, le=1000.0,
        description="views whose points the optimised pose moved farther than this from the arm's pose are dropped (voxels)",
    )
    anchor: Literal["measured", "root"] = Field(
        "measured",
        description="measured: place the registered views where the arm's poses put them on average (least squares); "
        "root: keep the first accepted view where the arm put it",
    )

    @model_validator(mode="after")
    def _scales(self) -> RegistrationConfig:
        if self.fine_voxels > self.coarse_voxels:
            raise ValueError(f"fine_voxels ({self.fine_voxels}) must not exceed coarse_voxels ({self.coarse_voxels})")
        return self


class ClusteringConfig(Strict):
    """Instances across views (thesis 5.3) and the density fallback (5.1.5); distances in voxels."""

    association_voxels: float = Field(
        4.0, gt=0.0, le=50.0, description="voxel of the occupancy grids compared by 3D IoU (voxels)"
    )
    iou_threshold: float = Field(
        0.3, gt=0.0, le=1.0, description="a view's instance joins a global one of its class at this 3D IoU (fraction)"
    )
    containment_threshold: float = Field(
        0.6, gt=0.0, le=1.0,
        description="... or when this fraction of the smaller of the two lies inside the other, e.g. a partial view (fraction)",
    )
    min_instance_points: int = Field(
        5, ge=1, description="a view's instance with fewer points is treated as having no instance evidence (points)"
    )
    dbscan_eps_voxels: float = Field(
        3.0, gt=0.0, le=100.0, description="DBSCAN neighbourhood for points without instance evidence (voxels)"
    )
    dbscan_min_points: int = Field(5, ge=1, description="DBSCAN core-point neighbours (points)")
    min_cluster_points: int = Field(
        5, ge=1, description="fallback clusters smaller than this, not touching an instance, stay unassigned (points)"
    )
    min_instance_views: int = Field(
        1, ge=1, description="global instances seen in fewer views are dropped, their points left unassigned (views)"
    )


class FusionConfig(Strict):
    """Multi-view fusion of segmented RGB-D views of a pruning region into one instance-labelled cloud."""

    voxel_size_m: float = Field(
        0.0025, gt=0.0002, le=0.05,
        description="the one scale: merged cloud keeps one point per voxel; every distance below is a multiple (m)",
    )
    view: ViewProcessingConfig = ViewProcessingConfig()
    registration: RegistrationConfig = RegistrationConfig()
    clustering: ClusteringConfig = ClusteringConfig()

    def m(self, voxels: float) -> float:
        """A distance given in voxels, in metres."""
        return float(voxels) * self.voxel_size_m


class SegmenterConfig(Strict):
    """Which segmenter turns frames into organ instances (``perception.segmenter``)."""

    source: str = Field(
        "oracle", pattern=r"^(oracle|model:.+)$",
        description="oracle: the simulator's true labels degraded to thesis-level noise (``mission.segmentation_noise``; "
        "the simulated robot only); model:FILE: the organ network of a checkpoint written by ``vineprune seg train``, "
        "which sees only the colour image, as on a real vine")
    score_threshold: float = Field(0.7, ge=0.0, le=1.0,
                                   description="a network's detections below this confidence are dropped (the thesis: 0.7)")
    device: Literal["auto", "cpu", "cuda"] = Field("cpu", description="where the network runs (auto: cuda when torch sees a GPU)")
    threads: int | None = Field(None, ge=1, le=256, description="torch threads for the network (null: torch's default)")

    @property
    def model_path(self) -> str | None:
        """The checkpoint of ``model:FILE``; None for the oracle."""
        return self.source[len("model:"):] if self.source.startswith("model:") else None


class PerceptionConfig(Strict):
    """Perception: segmentation, fusion, plant graph."""

    segmenter: SegmenterConfig = SegmenterConfig()
    fusion: FusionConfig = FusionConfig()
