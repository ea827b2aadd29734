"""Typed configuration of the plant model and the agronomic pruning rules (section ``rules`` of the root config).

Agronomic parameters are first-class (architecture convention 8): count nodes, the vigour band (mm), the angles
of eqs. 4.1 / 4.2 (deg), the spacing threshold of eq. 4.4 (m), the distance ``d`` of eq. 4.5 (m), and the
decision table itself (``decision_table``: rows tried in order, the first whose conditions all hold decides).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from core.config import Strict

Decision = Literal["clean_cut", "base_bud_cut", "spur_cut", "replacement_cut", "no_cut"]
Location = Literal["dorsal", "intermediate", "ventral"]
ParentClass = Literal["cordon", "arm", "spur"]


class PlantGraphConfig(Strict):
    """Building the plant graph from the fused instances (thesis 4.2.1, in 3D)."""

    min_views: int = Field(
        3, ge=1, le=100,
        description="an arm, spur or cane instance seen in fewer views is a segmentation false positive and dropped (views)",
    )
    min_node_views: int = Field(2, ge=1, le=100, description="the same for nodes (views)")
    min_points: int = Field(15, ge=3, description="instances with fewer fused points are dropped (points)")
    outlier_link_m: float = Field(
        0.015, gt=0.0, le=0.2,
        description="points of an instance closer than this are linked into pieces; see outlier_fraction (m)",
    )
    outlier_fraction: float = Field(
        0.1, ge=0.0, le=1.0,
        description="pieces of an instance with fewer points than this fraction of its largest piece are flying "
        "pixels and left out (0: keep every point) (fraction)",
    )
    skeleton_voxel_m: float = Field(
        0.006, gt=0.0005, le=0.05,
        description="grid of the coarse skeleton the axis is ordered along; at least 0.8 of the organ's width (m)",
    )
    axis_step_m: float = Field(0.008, gt=0.001, le=0.05, description="spacing of the fitted axis vertices (m)")
    bandwidth_widths: float = Field(
        1.5, gt=0.1, le=20.0, description="axis smoothing bandwidth of arms, spurs and canes, in organ widths"
    )
    cordon_bandwidth_widths: float = Field(
        3.0, gt=0.1, le=50.0, description="the same for the cordon, whose top the regions' roots hide (organ widths)"
    )
    axis_interpolate_one_sided: bool = Field(
        False,
        description="where the axis' local fit has its points on one side only (beside a stretch hidden in every "
        "view, longer than the bandwidth) and its extrapolation runs off (axis_one_sided_tolerance), interpolate the "
        "axis between the fits on either side and the one-sided neighbourhoods' mean points instead: the "
        "extrapolation can fold the axis back on itself (off by default: net even on eval rules at perfect, "
        "docs/rules-history.md)",
    )
    axis_one_sided_tolerance: float = Field(
        0.5, ge=0.0, le=5.0,
        description="with axis_interpolate_one_sided, a run of one-sided fits is replaced only where its "
        "extrapolation lies more than this many bandwidths (about 1.5 organ widths each) off the interpolated "
        "course; 0: every one-sided fit (with 0 the mission benchmark's vine 4 got a wrong second cut and a "
        "collision)",
    )
    attach_tolerance_m: float = Field(
        0.02, gt=0.0, le=0.2,
        description="a child's origin may lie this far outside its parent's surface and still grow from it (m)",
    )
    branch_preference_m: float = Field(
        0.005, ge=0.0, le=0.05,
        description="an organ whose end lies about as close (within this) to an arm or spur as to the cordon grows "
        "from the arm or spur: the cordon's thick wood is near every organ's start at a region's base (m)",
    )
    attach_tie_m: float = Field(
        0.005, ge=0.0, le=0.05,
        description="parents whose surfaces lie within this of the closest one to an organ's axis end are told apart "
        "by the organ's own points within emerge_window_m of that end: the closest to them wins (0: the axis end "
        "alone decides) (m)",
    )
    reach_back_m: float = Field(
        0.06, ge=0.0, le=0.3,
        description="an arm, spur or cane starting farther than attach_tolerance_m from every allowed parent (its base "
        "hidden) grows from the parent its axis, extended straight back this far, runs into (0: off) (m)",
    )
    tip_extension_m: float = Field(
        0.03, ge=0.0, le=0.2,
        description="canes hide the tip of the arm or spur they grow from: its axis may go on this far past its seen "
        "end to meet them (m)",
    )
    emerge_window_m: float = Field(
        0.02, ge=0.0, le=0.1,
        description="where an arm, spur or cane is seen to emerge along its parent: the median, projected on the "
        "parent's axis, of its points within this of its lowest seen point along its axis (0: off, only where its "
        "extrapolated axis leaves the parent's surface) (m)",
    )
    emerge_seen_weight: float = Field(
        0.5, ge=0.0, le=1.0,
        description="where an organ emerges along its parent: this weight on where it is seen to emerge, the rest on "
        "where its extrapolated axis leaves the parent's surface (ratio)",
    )
    emerge_gap_m: float = Field(
        0.01, ge=0.0, le=0.1,
        description="the seen emergence is used only when the lowest seen point lies within this of the parent's "
        "surface (farther: its base is hidden) (m)",
    )
    junction_window_m: float = Field(
        0.02, ge=0.0, le=0.1,
        description="where a cane emerges from a spur or an arm, by the junction model: a cylinder of the cane's radius "
        "is fitted to its points within this of its lowest seen point along its axis, one of the parent's to the "
        "parent's points within junction_parent_window_m below the emergence of the two cues above, and the cane "
        "emerges where its cylinder's axis leaves the parent's cylinder (0: off, the mean of the two cues) (m)",
    )
    junction_parent_window_m: float = Field(
        0.03, gt=0.0, le=0.1,
        description="the junction model's parent cylinder is fitted to the parent's points this far below the cues' "
        "emergence (m)",
    )
    junction_max_misfit_m: float = Field(
        0.0005, gt=0.0, le=0.01,
        description="the junction model is used only when both cylinders fit their points this well (the median "
        "distance of the points from the surface): with depth noise of a millimetre or more (the thesis' D405) the "
        "fit slides along the junction and the cues' mean is the better (m)",
    )
    junction_min_angle_deg: float = Field(
        10.0, ge=0.0, le=60.0,
        description="the junction model is used only when the two fitted axes cross at least at this angle: a "
        "lateral error e of the cylinders moves where the cane's axis leaves the parent's by about e / sin(angle), "
        "and a cane continuing its parent's axis (growing from its tip) has no side exit to find (deg)",
    )
    junction_fit_parent_radius: bool = Field(
        True,
        description="the junction model fits the parent cylinder's radius too (from the parent's median one, kept "
        "within half and twice it; false: the median of its measured diameters, which canes hiding the parent's top "
        "pull small)",
    )
    junction_fit_child_radius: bool = Field(
        False,
        description="the junction model fits the cane cylinder's radius too (from the cane's median one over its first "
        "6 cm, kept within half and twice it; false: that median, which the parent's wood merged into the cane's "
        "first centimetres can pull large)",
    )
    junction_moves_base: bool = Field(
        True,
        description="where the junction model places a cane's emergence, its base (base_s: where its axis leaves the "
        "parent's wood, along the cane) moves there too: the base-bud cut, the vigour window and the base bud's "
        "margin start from it (false: the base stays where the cane's perceived axis leaves the parent)",
    )
    junction_min_points: int = Field(
        12, ge=6, le=10000,
        description="the junction model needs this many points of each organ in its window, else the cues' mean is "
        "kept",
    )
    node_tolerance_m: float = Field(
        0.012, gt=0.0, le=0.1, description="a node's centre may lie this far outside its cane's surface (m)"
    )
    node_tie_m: float = Field(
        0.004, ge=0.0, le=0.05,
        description="canes whose surfaces are within this of the closest one to a node's centre (side by side at "
        "their spur) are told apart by where the node's visible surface lies (m)",
    )
    node_swell: float = Field(
        1.4, ge=1.0, le=3.0,
        description="a node is this many times as wide as its cane (the swelling of a bud; ratio)",
    )
    node_base_margin_m: float = Field(
        0.006, ge=0.0, le=0.05,
        description="a node within this of where its cane leaves the parent is a bud crowded at the cane's base (its "
        "base buds, or a blind bud on the parent's wood), not a count node (m)",
    )
    node_merge_m: float = Field(
        0.015, gt=0.0, le=0.1, description="nodes closer than this along one cane are one node seen in pieces (m)"
    )
    join_gap_m: float = Field(
        0.05, ge=0.0, le=0.3,
        description="a cane piece starting this close to the end of another, in line with it, continues it (m)",
    )
    join_angle_deg: float = Field(35.0, gt=0.0, le=90.0, description="... within this angle of its direction (deg)")
    depth_bias_correction: bool = Field(
        True,
        description="the camera sees the front half of an organ: move its fitted axis back by pi/4 of its radius",
    )


class VigourConfig(Strict):
    """Vigour (basal cane diameter) estimation (thesis eq. 4.3 / 5.1.6)."""

    estimator: Literal["mask_width", "silhouette", "baseline"] = Field(
        "mask_width",
        description="mask_width: the trimmed mean over the views of the cane's mask width across its axis times the "
        "axis' depth (needs the segmented views; falls back to silhouette without them); silhouette: the same "
        "width read on the fused points' rays; baseline: the thesis' 20 vertical segments with outlier removal",
    )
    from_m: float = Field(
        0.01, ge=0.0, le=0.2, description="vigour is the mean diameter from here (m above where the cane leaves its parent)"
    )
    to_m: float = Field(0.06, gt=0.0, le=0.3, description="... to here (m above where the cane leaves its parent)")
    min_mask_views: int = Field(2, ge=1, le=100, description="mask_width: views that must measure the cane (views)")
    occluder_px: float = Field(
        2.0, ge=0.0, le=20.0,
        description="mask_width: a width sample whose run ends this close to another organ's mask in front (the "
        "parent the cane grows out of, a neighbour) is left out: it measures a sliver; so is one whose projected axis "
        "lies behind another surface in that view (depth nearer than the axis by more than the cane's radius plus "
        "depth_edge_m: the mask there is what hides it) (0: keep them all) (px)",
    )
    depth_edge_px: float = Field(
        2.0, ge=0.0, le=10.0,
        description="mask_width: each edge of the mask's run across the cane moves by up to this onto the depth "
        "image's edge of the cane (a segmenter's boundary is off by a pixel or two; 0: the mask's edges) (px)",
    )
    depth_edge_m: float = Field(
        0.015, gt=0.0, le=0.1,
        description="mask_width: depth within the cane's radius plus this of its axis' depth is the cane's (m)",
    )
    seen_gap_m: float = Field(
        0.004, ge=0.0, le=0.05,
        description="mask_width: the cane's mask is read only at axis samples within this of one of its own cloud "
        "points (along the axis): where no point of it lies the cane was hidden in every view, its axis is "
        "interpolated there, and the mask on that axis is the occluder's (0: every sample) (m)",
    )
    hidden_step_m: float = Field(
        0.05, ge=0.0, le=0.2,
        description="mask_width: the cane is measured over this stretch just above the window as well: its widths, "
        "brought down to the window along the cane's measured taper, join the window's (a window hidden in most "
        "views is measured there) (0: the window alone) (m)",
    )
    hidden_reach_m: float = Field(
        0.2, ge=0.0, le=0.5,
        description="mask_width: when fewer than min_mask_views views measured the window and the hidden_step_m above "
        "it (a neighbour in front of the cane's base in every view), the cane is read further up, hidden_step_m at a "
        "time, until that many views have, or this far above the window; the taper carries those widths down to it, "
        "and the plan warns (0: no further) (m)",
    )
    width_percentile: float = Field(
        65.0, ge=50.0, le=95.0,
        description="mask_width: a view's width is this percentile of its samples across the cane: above the median, "
        "since an organ in front only ever narrows a sample; not far above it, since the widths come in whole pixels "
        "and a high percentile of them leans wide (%)",
    )
    taper_min_span_m: float = Field(
        0.02, ge=0.0, le=0.2,
        description="mask_width: the cane's taper (the slope of its widths along its axis, Theil-Sen over every view's "
        "samples) is fitted when they span this much of it, else taken as none (m)",
    )
    taper_max_per_m: float = Field(
        4.0, gt=0.0, le=100.0,
        description="mask_width: a fitted taper steeper than this fraction of the cane's width per metre is not its "
        "taper (a neighbour hiding more of it further up, an axis leaving it): none is used then (1/m)",
    )
    baseline_segments: int = Field(20, ge=2, le=200, description="vertical segments of the baseline estimator")
    baseline_outlier_iqr: float = Field(
        1.5, gt=0.0, le=10.0, description="baseline: segment widths beyond this many IQRs of the quartiles are outliers"
    )
    slice_m: float = Field(0.01, gt=0.0005, le=0.05, description="silhouette: length of the slices along the axis (m)")
    edge_loss_px: float = Field(
        1.0, ge=0.0, le=10.0,
        description="pixels each mask edge loses before back-projection (fusion's erode_px); added back to the width (px)",
    )
    surface_tolerance_m: float = Field(
        0.012, gt=0.0, le=0.1, description="silhouette: points farther than this outside the organ are ignored (m)"
    )

    @model_validator(mode="after")
    def _window(self) -> VigourConfig:
        if self.from_m >= self.to_m:
            raise ValueError(f"from_m ({self.from_m}) must be below to_m ({self.to_m})")
        return self


class AssessmentConfig(Strict):
    """Thresholds of the per-region assessments (thesis 4.2.2)."""

    alpha_dorsal_deg: float = Field(120.0, gt=0.0, lt=180.0, description="eq. 4.1: arc on top of the cordon that is dorsal (deg)")
    alpha_ventral_deg: float = Field(
        120.0, gt=0.0, lt=180.0, description="eq. 4.1: arc under the cordon that is ventral (deg)"
    )
    location_probe_m: float = Field(
        0.01, ge=0.0, le=0.1,
        description="eq. 4.1: the root's direction is read this far outside the cordon's surface (m)",
    )
    alpha_lateral_deg: float = Field(
        30.0, gt=0.0, lt=90.0, description="eq. 4.2: largest lean along the row of a vertical basal cane (deg)"
    )
    alpha_cross_deg: float = Field(
        30.0, gt=0.0, lt=90.0, description="eq. 4.2: largest lean across the row of a vertical basal cane (deg)"
    )
    verticality_length_m: float = Field(
        0.15, ge=0.0, le=1.0,
        description="eq. 4.2 is measured on the chord from where the basal cane emerges to this far along it (its "
        "seen end when shorter); 0: the whole seen cane, as the thesis did (whose top depends on the framing) (m)",
    )
    verticality_start: Literal["junction", "axis"] = Field(
        "junction",
        description="where the perceived chord starts: junction: where the junction model's cylinder axis of the "
        "basal cane leaves its parent's wood, where the model fitted it (the fitted axis' first centimetres, where "
        "the cane's underside merges into its parent, are pulled sideways); axis: on the fitted axis (with "
        "verticality_base_skip_m); the expert's truth takes the true axis point",
    )
    verticality_base_skip_m: float = Field(
        0.01, ge=0.0, le=0.1,
        description="where the chord starts on the fitted axis, its start is carried back down from this far above "
        "where the basal cane emerges, along the axis' chord over the next 3 cm; 0: the axis point itself (m)",
    )
    vigour_band_mm: tuple[float, float] = Field(
        (7.0, 18.0), description="basal canes with vigour inside [min, max] are kept (mm)"
    )
    spacing_threshold_m: float = Field(
        0.075, ge=0.0, le=1.0, description="eq. 4.4: a new region closer than this to its neighbour is too close (m)"
    )
    spacing_aggregate: Literal["min", "max"] = Field(
        "min",
        description="eq. 4.4 over the two adjacent regions: min (the text: closer than the threshold to a neighbour) "
        "or max (the thesis' formula)",
    )

    @model_validator(mode="after")
    def _band(self) -> AssessmentConfig:
        lo, hi = self.vigour_band_mm
        if not 0.0 <= lo < hi:
            raise ValueError(f"vigour_band_mm: expected 0 <= min < max, got {[lo, hi]}")
        return self


class PlacementConfig(Strict):
    """Where the cuts go (thesis eq. 4.5 and Fig. 5.6)."""

    count_nodes: int = Field(2, ge=1, le=10, description="count nodes kept on the kept cane (N)")
    cut_above_node_m: float = Field(
        0.035, gt=0.0, le=0.2,
        description="eq. 4.5's d: the cut goes this far above node N when node N + 1 is missing, and this far above "
        "the cane's base for a base-bud cut without a node (m)",
    )
    min_parent_span_m: float = Field(
        0.02, ge=0.0, le=0.2,
        description="the second cut on the parent is made only when the parent extends this far above where the "
        "kept cane emerges (the cut, half way, is then half of it from the kept cane) (m)",
    )
    span_uncertainty_m: float = Field(
        0.005, ge=0.0, le=0.05,
        description="a *measured* span counts as reaching min_parent_span_m when it is at most this much shorter: "
        "where the parent is short the second cut is optional, so a perceived graph errs on the side of making it "
        "(the expert, who sees the true span, does not) (m)",
    )
    next_organ_margin_m: float = Field(
        0.005, ge=0.0, le=0.05,
        description="a second cut moved up the parent to clear the kept cane stays this far below where the next "
        "organ up is *measured* to emerge: above, it may pass over the next organ's true emergence and leave it on "
        "the plant (the expert, who sees the true geometry, uses 0) (m)",
    )
    next_organ_margin_fallback_m: float = Field(
        0.0015, ge=0.0, le=0.05,
        description="when no point of the span clears the kept cane next_organ_margin_m below the next organ, the "
        "search goes on up to this far below it, rather than leave the parent above the kept cane uncut; at most "
        "next_organ_margin_m (larger: never used) (m)",
    )
    first_node_within_m: float = Field(
        0.06, ge=0.0, le=0.3,
        description="a cane's first count node lies within this of where it leaves its parent (its base buds below "
        "it): when the first node seen lies further up and the cane has a stretch below it longer than "
        "hidden_stretch_m that no view saw (no cloud point of it), one node is presumed hidden there and counted "
        "(0: count only the nodes seen) (m)",
    )
    hidden_stretch_m: float = Field(
        0.02, gt=0.0, le=0.2,
        description="the shortest stretch of a cane, from its base up to its first node seen, with no cloud point of "
        "it that can hide a node (first_node_within_m) (m)",
    )
    kept_clearance_m: float = Field(
        0.002, ge=0.0, le=0.05,
        description="the second cut is not made when the parent's surface there comes closer than this to the kept "
        "cane: the blades would hit it (m)",
    )
    clean_cut_offset_m: float = Field(
        0.01, ge=0.0, le=0.1, description="a clean cut goes this far outside the cordon's surface, on the root (m)"
    )
    follow_up_within_m: float = Field(
        0.15, ge=0.0, le=0.5,
        description="when the node a cut is placed above is missing (the kept cane's node N + 1, a base-bud cut's "
        "first node) and the cane's seen end lies less than this beyond the last node seen (its base for a base-bud "
        "cut), the plan asks for a follow-up scan centred on that end (``CutPlan.follow_up``): the cane may run on "
        "out of the scan's views; 0: never (m)",
    )
    second_look_scale: float = Field(
        1.6, ge=0.0, le=4.0,
        description="when a second cut is dropped because the parent's surface comes closer than kept_clearance_m to "
        "the kept cane everywhere it may go, the plan asks for a second look (``CutPlan.second_look``): the region is "
        "scanned again, centred on the same target, with the square pattern this many times wider, and its cuts are "
        "planned again from both scans (a cane seen to hug its parent is often one whose gap to it, or a neighbour "
        "touching it, the first views did not separate); 0: never (factor)",
    )

    @model_validator(mode="after")
    def _second_look(self) -> PlacementConfig:
        if 0.0 < self.second_look_scale < 1.0:
            raise ValueError(f"second_look_scale: expected 0 (off) or at least 1 (a wider pattern), got {self.second_look_scale}")
        return self


class Conditions(Strict):
    """Conditions of one decision-table row; a condition left out (null) always holds, all given must hold."""

    location: list[Location] | None = Field(None, description="the region's location is one of these (eq. 4.1)")
    has_cane: bool | None = Field(None, description="the region has (true) or has no (false) cane")
    new_region: bool | None = Field(None, description="the basal cane grows on the cordon (a new region)")
    too_close: bool | None = Field(None, description="eq. 4.4 spacing below the threshold")
    vertical: bool | None = Field(None, description="the basal cane is vertical (eq. 4.2)")
    vigour_in_band: bool | None = Field(None, description="the basal cane's vigour is inside vigour_band_mm")
    basal_parent: list[ParentClass] | None = Field(None, description="the basal cane's parent class is one of these")
    growth: list[Literal["up", "down"]] | None = Field(None, description="the basal cane grows up or down")


class DecisionRow(Strict):
    """One row of the decision table."""

    when: Conditions = Field(Conditions(), description="conditions that must all hold (none: always)")
    cut: Decision = Field(..., description="the decision when they do")
    reason: str = Field("", description="why, in the agronomist's words (reported with the decision)")


DEFAULT_TABLE: tuple[DecisionRow, ...] = (
    DecisionRow(when=Conditions(location=["ventral"]), cut="clean_cut", reason="ventral region"),
    DecisionRow(when=Conditions(has_cane=False), cut="no_cut",
                reason="no cane seen in the region: left for a person (not in the thesis' table)"),
    DecisionRow(when=Conditions(new_region=True, too_close=True), cut="clean_cut",
                reason="new region too close to its neighbour"),
    DecisionRow(when=Conditions(vertical=True, vigour_in_band=True, basal_parent=["spur", "cordon"]), cut="spur_cut",
                reason="vertical basal cane of good vigour on a spur or the cordon"),
    DecisionRow(when=Conditions(vertical=True, vigour_in_band=True, basal_parent=["arm"]), cut="replacement_cut",
                reason="vertical basal cane of good vigour on an arm"),
    DecisionRow(when=Conditions(), cut="base_bud_cut", reason="basal cane not vertical or out of the vigour band"),
)


class RulesConfig(Strict):
    """The plant model and the agronomic pruning rules (thesis 1.2, 4.2, 5.1.6)."""

    plant: PlantGraphConfig = Field(PlantGraphConfig(), description="building the plant graph from the fused cloud")
    vigour: VigourConfig = Field(VigourConfig(), description="the basal cane's vigour (diameter) estimation")
    assessment: AssessmentConfig = Field(AssessmentConfig(), description="thresholds of the per-region assessments")
    placement: PlacementConfig = Field(PlacementConfig(), description="where the cuts go")
    decision_table: list[DecisionRow] = Field(
        list(DEFAULT_TABLE),
        description="rows tried in order; the first whose conditions all hold decides; the last must have none",
    )

    @model_validator(mode="after")
    def _table(self) -> RulesConfig:
        if not self.decision_table:
            raise ValueError("decision_table: needs at least one row")
        last = self.decision_table[-1].when
        if any(getattr(last, name) is not None for name in type(last).model_fields):
            raise ValueError("decision_table: the last row must have no conditions, so that every region gets a decision")
        return self
