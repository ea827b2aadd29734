"""Typed configuration of the robot model (section ``robot`` of the config file)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from core.config import Joints7, Strict, Vec3


class HandEyeConfig(Strict):
    """Pose of ``camera_color_optical_frame`` in ``end_effector_link`` (the hand-eye calibration)."""

    xyz_m: Vec3 = Field((0.0, -0.065, 0.06), description="translation (m)")
    rpy_rad: Vec3 = Field((0.0, 0.0, 0.0), description="roll, pitch, yaw (rad), URDF convention")


class JawConfig(Strict):
    """One jaw: a plate beside the opening, from the pivot towards the tip, tapering (shears.md section 1).

    The plate lies in the tool's x-z plane. Its inner edge runs along the tool axis, at half the
    opening from it; the plate is modelled as ``ShearsConfig.jaw_segments`` boxes, each as wide as the plate at its
    root end (the boxes cover the plate)."""

    thickness_m: float = Field(description="extent along the pivot bolt, tool y (m)", gt=0.0, le=0.03)
    length_m: float = Field(description="pivot to tip, along the tool axis (m)", gt=0.0, le=0.2)
    root_width_m: float = Field(description="width across the opening (tool x) at the pivot (m)", gt=0.0, le=0.06)
    tip_width_m: float = Field(description="width across the opening (tool x) at the tip (m)", gt=0.0, le=0.06)


class TouchConfig(Strict):
    """What the jaws may touch (shears.md section 2): wood, lightly, near the cut being engaged, slowly.
 Such a contact is a *touch*, counted per cut; any other contact is a collision. The planner plans against
    the same rule with its own margins (``planning.collision.touch_margin_m``), the fake's referee judges the executed
    motion against it."""

    max_depth_m: float = Field(0.002, ge=0.0, le=0.01,
                               description="deepest modelled overlap of a jaw with wood that is still a touch (m)")
    engage_radius_m: float = Field(
        0.04, gt=0.0, le=0.2,
        description="a touch only while the blade centre is within this of the cut being engaged: on the final "
        "approach, while closing, on the way off (m)")
    engage_speed_m_s: float = Field(
        0.10, gt=0.0, le=1.0,
        description="a touch only while the blade centre moves no faster than this; the planner slows every motion "
        "within engage_radius_m of a cut to it (m/s)")
    strict: bool = Field(False, description="no touch at all: every contact of a jaw with wood is a collision, and the "
                                            "planner lets the jaws touch only the organ being cut")


class ShearsConfig(Strict):
    """The shears: geometry in ``end_effector_link``, actuation, what they may touch (shears.md).

    x across the opening, y along the pivot bolt, z along the tool axis toward the tips: the motor body from the
    mount, the head, the two jaws from the pivot. One description for the planner, the fake's referee and the expected
    cuts."""

    tcp_offset_m: float = Field(0.20, gt=0.05, lt=0.5, description="blade centre (the TCP) along the tool z axis (m)")
    pivot_to_tcp_m: float = Field(
        0.025, gt=0.0, lt=0.2, description="the blade centre lies this far beyond the pivot, inside the opening (m)")
    opening_m: float = Field(0.03, gt=0.005, lt=0.1, description="opening between the open jaws at the blade centre (m)")
    blade: JawConfig = JawConfig(thickness_m=0.003, length_m=0.060, root_width_m=0.018, tip_width_m=0.006)
    hook: JawConfig = JawConfig(thickness_m=0.006, length_m=0.050, root_width_m=0.016, tip_width_m=0.010)
    jaw_segments: int = Field(3, ge=1, le=10, description="boxes per jaw modelling its taper")
    head_width_m: float = Field(0.040, ge=0.0, le=0.2, description="the head behind the pivot, across the opening (m)")
    head_thickness_m: float = Field(0.030, ge=0.0, le=0.2, description="the head, along the pivot bolt (m)")
    head_length_m: float = Field(0.040, ge=0.0, le=0.3, description="the head, along the tool axis (m; 0: no head)")
    body_radius_m: float = Field(
        0.016, gt=0.0, lt=0.1, description="the motor body's radius, a cylinder from the mount to the head (m)")
    max_cut_diameter_mm: float = Field(25.0, gt=0.0, le=60.0, description="largest organ the blades cut (mm)")
    actuation_s: float = Field(0.4, gt=0.0, le=5.0, description="time to close or open the blades (s)")
    touch: TouchConfig = TouchConfig()

    @model_validator(mode="after")
    def _fits(self) -> ShearsConfig:
        for name, jaw in (("blade", self.blade), ("hook", self.hook)):
            if jaw.length_m <= self.pivot_to_tcp_m:
                raise ValueError(f"{name}.length_m: {jaw.length_m} m does not reach the blade centre "
                                 f"({self.pivot_to_tcp_m} m beyond the pivot)")
        if self.body_length_m <= 0.0:
            raise ValueError(f"head_length_m: {self.head_length_m} m leaves no room for the motor body between the "
                             f"mount and the pivot ({self.tcp_offset_m - self.pivot_to_tcp_m} m)")
        return self

    @property
    def pivot_z_m(self) -> float:
        """The pivot along the tool axis (m)."""
        return self.tcp_offset_m - self.pivot_to_tcp_m

    @property
    def body_length_m(self) -> float:
        """The motor body's length, from the mount to the head's back (m)."""
        return self.pivot_z_m - self.head_length_m


class LimitsConfig(Strict):
    """Joint limits beyond the URDF (which holds position and velocity limits)."""

    acceleration_rad_s2: Joints7 = Field(
        (8.6,) * 7, description="per-joint acceleration limit (rad/s^2), ros2_kortex MoveIt joint_limits.yaml"
    )
    jerk_rad_s3: Joints7 = Field(
        (50.0,) * 7,
        description="per-joint jerk limit (rad/s^3); Kinova publishes none, chosen for smooth ruckig moves",
    )
    velocity_scale: float = Field(1.0, gt=0.0, le=1.0, description="fraction of the URDF velocity limit used")
    acceleration_scale: float = Field(1.0, gt=0.0, le=1.0, description="fraction of the acceleration limit used")


class NamedConfigurations(Strict):
    """Named joint configurations (rad), joint_1..joint_7."""

    home: Joints7 = Field((0.0, 0.26, 3.14, -2.27, 0.0, 0.96, 1.57), description="Kinova's SRDF Home pose")
    detect: Joints7 = Field(
        (0.0, -1.796, 3.14159, -2.2774, 0.0, -1.2386, -1.5708),
        description="camera at (-0.03, 0, 0.50) m in base_link looking along +x, 8.5 deg down, image upright",
    )
    fold: Joints7 = Field(
        (0.0, -0.34, 3.14, -2.54, 0.0, -0.87, -1.57),
        description="Kinova's Retract pose, wrist turned so the D405 clears the arm: shears over the base",
    )

    @field_validator("home", "detect", "fold")
    @classmethod
    def _within_joint_limits(cls, q: Joints7) -> Joints7:
        """A named configuration lies inside the Gen3's joint limits (``planning.gen3_urdf.GEN3_JOINTS``)."""
        from planning.gen3_urdf import GEN3_JOINTS  # imports this module: not at the top

        for value, j in zip(q, GEN3_JOINTS, strict=False):
            if j.lower is not None and j.upper is not None and not j.lower <= value <= j.upper:
                raise ValueError(f"{j.name} = {value:g} rad is outside its joint limits [{j.lower:g}, {j.upper:g}] rad")
        return q


class RobotConfig(Strict):
    """The arm, its tool and camera."""

    hand_eye: HandEyeConfig = HandEyeConfig()
    shears: ShearsConfig = ShearsConfig()
    limits: LimitsConfig = LimitsConfig()
    named: NamedConfigurations = NamedConfigurations()


class IKConfig(Strict):
    """Damped-least-squares inverse kinematics."""

    damping: float = Field(0.05, gt=0.0, le=1.0, description="DLS damping lambda (m, rad)")
    max_iterations: int = Field(120, ge=5, le=2000, description="iterations per seed")
    position_tolerance_m: float = Field(0.0005, gt=0.0, le=0.01, description="position error to accept (m)")
    orientation_tolerance_deg: float = Field(0.5, gt=0.0, le=10.0, description="orientation error to accept (deg)")
    seeds: int = Field(8, ge=1, le=200, description="seeds tried: current, named configurations, then random")
    max_step_rad: float = Field(0.25, gt=0.0, le=2.0, description="largest joint change per iteration (rad)")


class CollisionConfig(Strict):
    """The planning collision world (python-fcl)."""

    voxel_m: float = Field(
        0.006, gt=0.001, le=0.1,
        description="grid of the vine cloud: one sphere per occupied voxel, at its points' centroid, of radius half of it (m)")
    vine_padding_m: float = Field(
        0.002, ge=0.0, le=0.05,
        description="extra margin on the vine spheres' radius (m): on the detect depth and the plant model's hidden wood; "
        "a scan's surface has its own (scan_surface.padding_m)")
    allowed_radius_m: float = Field(
        0.03, ge=0.0, le=0.2,
        description="the blade centre this close to a cut is on it: the wood against the jaws there may be touched on the "
        "way off or onto it (m)")
    anchor_tolerance_m: float = Field(
        0.002, ge=0.0, le=0.01,
        description="on a cut, the vine spheres this close to a jaw (and within allowed_radius_m of the blade centre) may be "
        "touched on the way off or onto it, as those it touches (m; 0: only those)")
    touch_margin_m: float = Field(
        0.005, ge=0.0, le=0.02,
        description="the planner lets a jaw touch a vine sphere (robot.shears.touch) only when the sphere's centre, a "
        "perceived surface point, lies no deeper in the jaw than robot.shears.touch.max_depth_m less this: the margin for "
        "the perceived surface's error: the scanned surface's tail reaches 4 mm, where the cut organ pressed 2.0-2.2 mm "
        "into a blade with the centres 2 mm out (m; the default keeps them 3 mm out of the jaws)")
    touch_radius_margin_m: float = Field(
        0.005, ge=0.0, le=0.05,
        description="the planner allows touches only while the blade centre is within robot.shears.touch.engage_radius_m "
        "less this of the cut (m)")
    front_plane: bool = Field(False, description="add the thesis' plane in front of the vine as an obstacle")
    front_plane_offset_m: float = Field(0.10, ge=0.0, le=1.0, description="plane distance in front of the cordon (m)")
    ground_margin_m: float = Field(0.05, ge=0.0, le=1.0, description="keep the arm this far above the ground (m)")
    row_keepout: bool = Field(
        True, description="in a perceived scene, keep the arm out of the row's plane under the wire where no camera has "
        "seen through: the trunks stand there, and the detect poses, which look at the cordon, do not see them")
    row_keepout_below_wire_m: float = Field(
        0.12, ge=0.0, le=2.0,
        description="the keep-out's top lies this far below the wire (m; the cuts near the cordon stay above it)")
    row_keepout_cell_m: float = Field(
        0.03, ge=0.005, le=0.2, description="the keep-out's cubes (m): a cell two camera views have seen through leaves it")
    row_keepout_half_width_m: float = Field(
        0.06, gt=0.0, le=0.5,
        description="the keep-out reaches this far either side of the wire's plane (m; a trunk is up to 7 cm thick, leaning)")
    local_radius_m: float = Field(1.2, gt=0.1, le=5.0, description="vine points farther than this from the base are ignored (m)")


class ScanSurfaceConfig(Strict):
    """How a region's scan becomes obstacle points of the planning scene (``planning.surface``)."""

    method: Literal["tsdf", "points"] = Field(
        "tsdf",
        description="tsdf: the surface the accepted views agree on (a truncated signed distance field of their depth) "
        "and the scan's points it does not explain; points: every point of the fused cloud as measured")
    voxel_m: float = Field(0.002, ge=0.0005, le=0.02, description="the TSDF's voxel (m)")
    trunc_voxels: float = Field(
        4.0, ge=1.0, le=20.0, description="the TSDF's truncation distance, in voxels (the band round each depth pixel "
        "that a view updates)")
    min_views: float = Field(
        2.0, ge=1.0, le=50.0, description="the surface is extracted where at least this many views updated the voxel")
    keep_m: float = Field(
        0.004, ge=0.0, le=0.05,
        description="a scan point farther than this from the TSDF surface and that no view looked straight past stays "
        "an obstacle as measured (m)")
    past_margin_m: float = Field(
        0.005, ge=0.0, le=0.05, description="a view looked past a point when its depth there lies this far beyond it (m)")
    padding_m: float = Field(
        0.001, ge=0.0, le=0.05,
        description="with tsdf, the margin the planning scene adds to the radius of this surface's spheres instead of "
        "collision.vine_padding_m: the surface averages the depth noise the detect depth and a scan's raw points keep "
        "(bench.diagnostics.scan_filter), but its error still reaches 4 mm (0: the head grazed a cane 4.3 mm from the "
        "nearest surface point, bench.diagnostics.collisions --seed 4) (m)")
    hidden_past_views: int = Field(
        2, ge=0, le=100,
        description="a point of the plant model's unseen wood (the organs' backs) that this many of the scan's views "
        "looked straight past is left out of the planning scene: the model lies off the wood there, in space the "
        "cameras saw empty (0: keep every point)")


class PlannerConfig(Strict):
    """Cartesian, joint-interpolation and sampling planners."""

    cartesian_step_m: float = Field(0.005, gt=0.0005, le=0.05, description="Cartesian waypoint spacing (m)")
    cartesian_step_deg: float = Field(2.0, gt=0.1, le=20.0, description="Cartesian orientation step (deg)")
    jump_threshold_rad: float = Field(0.15, gt=0.0, le=2.0, description="largest joint change between waypoints (rad)")
    joint_resolution_rad: float = Field(0.02, gt=0.001, le=0.5, description="collision-check spacing in joint space (rad)")
    sampling_iterations: int = Field(
        400, ge=1, le=10**7,
        description="iterations of OMPL RRTConnect before it gives up (seeded from the planner's generator: the same "
        "problem gets the same path)")
    sampling_time_s: float = Field(
        3.0, gt=0.0, le=30.0,
        description="wall-clock cap of one RRTConnect call (s); a safety net only: a call it stops is not reproducible")
    sampling_range_rad: float = Field(0.6, gt=0.0, le=5.0, description="RRTConnect step (rad)")
    validate_resolution_rad: float = Field(0.005, gt=0.001, le=0.2, description="fine validator spacing (rad)")


class TaskConfig(Strict):
    """The four pruning tasks (thesis chapter 6)."""

    approach_distances_m: tuple[float, ...] = Field(
        (0.08, 0.05, 0.12, 0.15), description="approach/retreat distances along the tool axis tried in order (m)"
    )
    retreat_tilts_deg: tuple[float, ...] = Field(
        (25.0,), description="when no back-off straight along the tool axis serves (none plans, or its timed trajectory "
        "fails the validator), back-offs tilted this far from it towards each of the tool's four sides are tried, at "
        "the first approach distance (deg; (): none): a hook wrapped round wood may leave it sideways where straight "
        "back would drag it"
    )
    cut_yaw_deg: tuple[float, ...] = Field(
        (0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 75.0, -75.0, 90.0, -90.0),
        description="approach rotations about the organ axis (deg)",
    )
    cut_pitch_deg: tuple[float, ...] = Field(
        (0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0),
        description="approach tilts towards or away from the organ (deg)",
    )
    cut_roll_deg: tuple[float, ...] = Field(
        (0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0), description="blade-plane rotations about the tool axis (deg)"
    )
    max_cut_poses: int = Field(6, ge=1, le=200, description="best-ranked cut poses tried by plan_to_cut")
    cut_pose_candidates: int = Field(
        600, ge=1, le=2000,
        description="reachable pose candidates plan_to_cut checks with IK and collision, per point (best first: the "
        "first collision-free ones end the search; a cut no pose fits costs them all)")
    cut_slide_m: tuple[float, ...] = Field(
        (0.003, -0.003, 0.006, -0.006, 0.01, -0.01, 0.015, 0.02),
        description="offsets along the organ tried, in order, when no pose at the pruning point is collision-free; "
        "only those inside the cut's window (the rules' bounds less a margin) (m)",
    )
    behind_limit_deg: float = Field(
        80.0, gt=0.0, le=180.0, description="max angle of the approach from the into-row direction (deg)"
    )
    scan_distance_m: float = Field(0.30, gt=0.07, le=1.0, description="camera distance to the scan target (m)")
    scan_yaw_deg: float = Field(10.0, ge=0.0, le=45.0, description="square pattern half-width in yaw (deg)")
    scan_pitch_deg: float = Field(5.0, ge=0.0, le=45.0, description="square pattern half-height in pitch (deg)")
    scan_views: int = Field(12, ge=1, le=100, description="frames captured along the square pattern")
    scan_edge_deviation_m: float = Field(
        0.05, gt=0.0, le=1.0,
        description="a scan edge whose camera path strays farther than this from the straight edge fails that scan "
        "variant (a joint-interpolated edge to another IK branch) (m)",
    )
    velocity_scale: float = Field(1.0, gt=0.0, le=1.0, description="fraction of the joint velocity limits used by the tasks")
    engage_speed_fraction: float = Field(
        0.9, gt=0.0, le=1.0,
        description="the tasks move the blade centre within robot.shears.touch.engage_radius_m of a cut at this "
        "fraction of robot.shears.touch.engage_speed_m_s")


    @field_validator("cut_slide_m")
    @classmethod
    def _slide_small(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        bad = [d for d in v if not np.isfinite(d) or abs(d) > 0.02]
        if bad:
            raise ValueError(f"offsets must be finite and within +-0.02 m, got {bad}")
        return v


class PlanningConfig(Strict):
    """Motion planning for the Gen3 and the shears."""

    ik: IKConfig = IKConfig()
    collision: CollisionConfig = CollisionConfig()
    scan_surface: ScanSurfaceConfig = ScanSurfaceConfig()
    planners: PlannerConfig = PlannerConfig()
    tasks: TaskConfig = TaskConfig()
    cost: str = Field("path_length", pattern="^(path_length|duration|clearance)$",
                      description="cost of alternatives(): path_length (of the shears), duration or clearance")
