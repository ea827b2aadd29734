"""Typed configuration of the mission tree (section ``mission``)."""

from __future__ import annotations

from pydantic import Field, model_validator

from core.config import Strict


class MissionConfig(Strict):
    """How the mission tree sequences and recovers."""

    tick_s: float = Field(0.05, gt=0.001, le=1.0, description="time between ticks of the tree (s, robot time)")
    timeout_s: float = Field(
        900.0, gt=1.0, description="robot time after which the mission is stopped safely (s; time paused by the "
        "operator does not count)")
    estop_wait_s: float = Field(
        60.0, ge=0.0, le=3600.0,
        description="after an e-stop or arm fault with the shears in the canopy, the safe stop waits this long for it to "
        "be cleared, then backs out along the tool axis; not cleared by then, the arm holds where it stopped (s, robot "
        "time)")
    safe_stop_timeout_s: float = Field(
        120.0, gt=1.0, le=3600.0,
        description="a safe stop (and the wait for the e-stop) that has not ended after this long is cut short: the "
        "runner halts the arm, opens the shears and ends the mission (s, robot time)")
    detect_yaw_offsets_rad: tuple[float, ...] = Field(
        (0.0, 0.45, -0.45), description="detect poses: joint_1 offsets from the named detect configuration (rad)"
    )
    detect_tilts_rad: tuple[float, ...] = Field(
        (0.6,), description="more detect poses at every yaw offset, each with joint_6 turned by one of these from "
        "the named detect configuration (positive: the camera looks up at the canes above the cordon), so that the "
        "planning scene holds the canopy wherever the arm may move; their depth joins the planning scene, regions come "
        "from the level poses (rad; empty: none; a negative tilt would look down, but from the detect configuration it "
        "puts the shears body into the shoulder and the move is refused)"
    )
    region_merge_m: float = Field(
        0.03, gt=0.0, le=0.5,
        description="detections closer than this are one region (m); the rules stage also recognises a region detected "
        "twice (duplicate_region_m), so this stays below the closest spacing of real regions",
    )
    max_region_distance_m: float = Field(
        0.85, gt=0.1, le=2.0, description="regions farther from the base are out of reach (m)")
    fused_replaces_m: float = Field(
        0.25, gt=0.0, le=2.0, description="a region's fused cloud replaces the detect depth this close to it (m)")
    fused_covers_m: float = Field(
        0.03, gt=0.0, le=0.5,
        description="of that detect depth, only what lies this close to a surface the scan saw, inside one of its "
        "accepted views' images, is replaced; the rest (outside the scan's view: the top of a cane taller than the scan "
        "looked) stays in the planning scene (m)")
    fused_seen_views: int = Field(
        2, ge=0, le=100,
        description="detect depth within fused_replaces_m that this many of the scan's accepted views looked through "
        "(within the fusion's depth range: empty, or on the surface they saw) is replaced too: the detect frames' noisier "
        "depth leaves stray voxels beside the canes that block the jaws (0: off)")
    fused_free_views: int = Field(
        6, ge=0, le=100,
        description="a point of a region's fused cloud that this many of the scan's accepted views looked straight past "
        "(their depth beyond it by fused_free_margin_m, or none) is left out of the planning scene: mixed pixels at the "
        "organs' edges and depth noise, which block the jaws' way between neighbouring canes (0: keep every point); with "
        "planning.scan_surface.method tsdf, the points the surface leaves are dropped when any view looked past them")
    fused_free_margin_m: float = Field(
        0.005, ge=0.0, le=0.1, description="a view looked past a point when its depth there lies this far beyond it (m)")
    fused_seen_margin_m: float = Field(
        0.01, ge=0.0, le=0.1,
        description="a scan view looked through a point when its depth at the point's pixel reaches at least this close "
        "in front of it (m)")
    min_fused_views: int = Field(6, ge=1, le=100, description="fusion must accept this many views, else rescan")
    max_rescans: int = Field(1, ge=0, le=5, description="rescans with a wider pattern before the region is given up")
    rescan_scale: float = Field(1.6, gt=1.0, le=4.0, description="pattern scale factor of each rescan")
    max_plan_attempts: int = Field(3, ge=1, le=3, description="plan a cut: best pose, next pose, sampling transits")
    max_exec_replans: int = Field(2, ge=0, le=10, description="re-plans after an aborted execution")
    max_jam_retries: int = Field(1, ge=0, le=5, description="retract and retry after a shears jam before skipping")
    max_region_attempts: int = Field(
        2, ge=1, le=5, description="attempts of a region's scan and rules before it is skipped (its cuts are never retried)")
    region_match_m: float = Field(
        0.06, gt=0.0, le=0.2,
        description="the rules plan the fused region whose origin is closest to the detected target along the row, "
        "when it is this close (m)",
    )
    duplicate_region_m: float = Field(
        0.025, ge=0.0, le=0.2,
        description="a fused region whose root grows this close to one already planned is the same region detected "
        "twice and is not pruned again (m)",
    )
    found_region_radius_m: float = Field(
        0.18, ge=0.0, le=0.5,
        description="a region root of a scan's plant graph this close to the scan's target that no detection accounts "
        "for becomes a region of the mission (0: never) (m)",
    )
    max_found_regions: int = Field(4, ge=0, le=20, description="regions added from scans at most, per mission")
    cut_window_margin_m: float = Field(
        0.005, ge=0.0, le=0.05,
        description="a cut slid along its organ to find a collision-free pose stays this far inside the rules' bounds "
        "(the node or base it is placed between) (m)",
    )
    defer_blocked_cuts: bool = Field(
        True, description="a cut no plan reaches is tried once more after the region's later cuts (they may remove "
        "what blocks it)")
    follow_up_scans: bool = Field(
        True, description="when the rules ask for it (a kept cane's node N + 1 not seen, its seen end close above node "
        "N: ``rules.placement.follow_up_within_m``), scan the region again centred on the cane's seen end and place "
        "its cut from what both scans show; a follow-up that cannot be planned or fused leaves the first plan")
    second_look_scans: bool = Field(
        True, description="when the rules ask for it (a second cut dropped: no point of its span clears the kept cane, "
        "``rules.placement.second_look_scale``), scan the region again with the pattern that many times wider and plan "
        "it again from both scans, before any follow-up; a second look that cannot be planned, executed or fused "
        "leaves the first plan")
    look_after_cut: bool = Field(
        True, description="after each cut, one depth frame from where the shears are (LookAtCut): the wood the plant "
        "model says the cut removed leaves the planning scene only where that frame sees past it; false: by the model "
        "alone, which forgets a spur growing from just below the cut that the model took for part of what fell")
    sequential_cuts: bool = Field(
        True, description="go cut to cut (plan_to_cut_sequential); false: back to detect after every cut, as the thesis did")
    segmentation_noise: str = Field("thesis", pattern="^(perfect|thesis)$",
                                    description="the simulator's oracle segmenter: perfect or thesis-level noise")

    @model_validator(mode="after")
    def _safe_stop_outlasts_the_wait(self) -> MissionConfig:
        if self.safe_stop_timeout_s <= self.estop_wait_s:
            raise ValueError(f"mission.safe_stop_timeout_s ({self.safe_stop_timeout_s}) must exceed mission.estop_wait_s "
                             f"({self.estop_wait_s}): the safe stop must outlast its wait for the e-stop")
        return self
