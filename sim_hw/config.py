"""Typed configuration of the simulated vineyard and the kinematic fake (section ``sim``)."""

from __future__ import annotations

from pydantic import Field, model_validator

from core.config import Strict, Vec3

Range = tuple[float, float]


def _check_range(name: str, r: tuple[float, float]) -> None:
    if r[0] > r[1]:
        raise ValueError(f"{name}: lower bound {r[0]} is above upper bound {r[1]}")


class ProceduralVineConfig(Strict):
    """Parameters of the seeded procedural vine generator (lengths in m, diameters in mm)."""

    wire_height_m: float = Field(0.90, ge=0.3, le=2.0, description="trellis wire height above the ground (m)")
    sides: int = Field(1, ge=1, le=2, description="cordon sides from the trunk: 1 unilateral, 2 bilateral")
    regions_per_side: tuple[int, int] = Field((4, 8), description="pruning regions on each side [min, max]")
    region_spacing_m: Range = Field((0.09, 0.20), description="distance between neighbouring regions (m)")
    close_pair_probability: float = Field(0.12, ge=0.0, le=1.0, description="chance a region crowds its neighbour")
    cordon_diameter_mm: Range = Field((40.0, 60.0), description="cordon diameter (mm)")
    location_weights: tuple[float, float, float] = Field(
        (0.65, 0.2, 0.15), description="relative frequency of dorsal, intermediate, ventral regions"
    )
    root_weights: tuple[float, float, float] = Field(
        (0.55, 0.25, 0.20), description="relative frequency of spur, arm, new-cane region roots"
    )
    canes_per_region: tuple[int, int] = Field((1, 4), description="canes in a region [min, max]")
    cane_diameter_mm: Range = Field((4.0, 20.0), description="cane diameter at its base (mm)")
    basal_cane_diameter_mm: Range = Field((5.0, 19.0), description="diameter of the region's basal cane (mm)")
    cane_length_m: Range = Field((0.22, 0.50), description="cane length (m)")
    node_spacing_m: Range = Field((0.04, 0.10), description="distance between successive nodes (m)")
    first_node_m: Range = Field((0.015, 0.04), description="arc length from where a cane leaves its parent's wood to its "
                                "first node (m)")
    bud_gap_m: float = Field(0.01, ge=0.0, le=0.05, description="least distance between the canes growing along one "
                             "spur or arm (m; closer when the spur is too short to hold them)")
    spur_length_m: Range = Field((0.025, 0.06), description="spur length (m)")
    spur_diameter_mm: Range = Field((10.0, 16.0), description="spur diameter (mm)")
    arm_length_m: Range = Field((0.06, 0.14), description="arm length (m)")
    arm_diameter_mm: Range = Field((15.0, 24.0), description="arm diameter (mm)")
    leaning_probability: float = Field(0.2, ge=0.0, le=1.0, description="chance a cane leans 30-60 deg")
    downward_probability: float = Field(0.08, ge=0.0, le=1.0, description="chance a cane grows downward")
    crossing_probability: float = Field(0.12, ge=0.0, le=1.0, description="chance a cane leans onto its neighbour")

    @model_validator(mode="after")
    def _ranges(self) -> ProceduralVineConfig:
        for name in type(self).model_fields:
            v = getattr(self, name)
            if isinstance(v, tuple) and len(v) == 2:
                _check_range(name, v)
                if min(v) < 0:
                    raise ValueError(f"{name}: values must be non-negative, got {list(v)}")
        if self.regions_per_side[0] < 1:
            raise ValueError("regions_per_side: at least 1 region a side")
        if self.canes_per_region[0] < 1:
            raise ValueError("canes_per_region: at least 1 cane a region")
        return self


class TruthConfig(Strict):
    """Thresholds that turn true geometry into region truth (thesis eqs. 4.1 and 4.2)."""

    alpha_dorsal_deg: float = Field(120.0, gt=0.0, lt=180.0, description="arc on top of the cordon that is dorsal")
    alpha_ventral_deg: float = Field(120.0, gt=0.0, lt=180.0, description="arc under the cordon that is ventral")
    alpha_lateral_deg: float = Field(30.0, gt=0.0, lt=90.0, description="max lean along the row for vertical")
    alpha_cross_deg: float = Field(30.0, gt=0.0, lt=90.0, description="max lean across the row for vertical")
    vigour_from_m: float = Field(0.01, ge=0.0, le=0.2, description="vigour is the mean diameter from here (m)")
    vigour_to_m: float = Field(0.06, gt=0.0, le=0.3, description="... to here along the basal cane (m)")


class ExpertConfig(Strict):
    """How finely the simulated expert tells a region's true measurements from the decision table's thresholds.

    The table is sharp (a basal cane of 6.9 mm gets a base-bud cut, one of 7.0 mm a spur cut) but the expert who
    applies it measures by hand: a caliper on a barked, elliptic cane, an eye on a cane's lean, a tape along the
    cordon. Where a true measurement lies within this of its threshold, the expert could take the decision
    either side of it, and a plan matching either is correct (the strict score keeps only the table's own side).
    0 makes the expert exact."""

    vigour_tolerance_mm: float = Field(
        0.25, ge=0.0, le=2.0, description="a basal cane's vigour this close to an edge of the vigour band (mm)"
    )
    angle_tolerance_deg: float = Field(
        1.0, ge=0.0, le=10.0, description="a verticality angle (eq. 4.2, lateral or cross) this close to its alpha (deg)"
    )
    spacing_tolerance_m: float = Field(
        0.003, ge=0.0, le=0.02, description="a new region's spacing this close to spacing_threshold_m (m)"
    )
    span_tolerance_m: float = Field(
        0.002, ge=0.0, le=0.01,
        description="a parent spanning less than min_parent_span_m plus this above the kept cane: the second cut "
        "may be made or not (m)",
    )


class CameraConfig(Strict):
    """The simulated D405 (colour-aligned depth)."""

    width: int = Field(848, ge=16, le=4096, description="image width (px)")
    height: int = Field(480, ge=16, le=4096, description="image height (px)")
    hfov_deg: float = Field(87.0, gt=10.0, lt=170.0, description="horizontal field of view (deg)")
    min_range_m: float = Field(0.07, ge=0.0, le=1.0, description="closest valid depth (m)")
    max_range_m: float = Field(1.5, gt=0.1, le=10.0, description="farthest depth reported (m)")
    frame_period_s: float = Field(0.033, gt=0.0, le=1.0, description="time between frames (s)")
    max_age_s: float = Field(0.5, gt=0.0, le=10.0, description="frames older than this at capture are refused as stale, "
                             "as the ROS 2 camera refuses them (s; the slow_camera fault)")


class DepthNoiseConfig(Strict):
    """D405-like depth noise; ``enabled: false`` gives perfect depth."""

    enabled: bool = Field(True, description="apply the noise model")
    sigma_at_half_m: float = Field(0.01, ge=0.0, le=0.1, description="depth std-dev at 0.5 m (m); grows as z^2")
    grazing_cos: float = Field(0.15, ge=0.0, le=1.0, description="|cos| of view angle below which depth is lost")
    grazing_drop_p: float = Field(0.7, ge=0.0, le=1.0, description="chance a grazing pixel has no depth")
    thin_px: float = Field(1.5, ge=0.0, le=20.0, description="organs thinner than this (px diameter) lose depth")
    thin_drop_p: float = Field(0.5, ge=0.0, le=1.0, description="chance a thin-organ pixel has no depth")
    edge_jump_m: float = Field(0.02, gt=0.0, le=1.0, description="depth step that makes an edge (m)")
    flying_p: float = Field(0.3, ge=0.0, le=1.0, description="chance an edge pixel becomes a flying pixel")


class FakeArmConfig(Strict):
    """The kinematic fake arm."""

    step_s: float = Field(0.01, gt=0.0, le=0.1, description="simulation step (s)")
    collision_check_s: float = Field(0.02, gt=0.0, le=0.5, description="time between collision checks (s)")
    limit_tolerance: float = Field(0.02, ge=0.0, le=0.5, description="relative slack before a limit violation")
    joint_state_timeout_s: float = Field(
        0.2, gt=0.0, le=5.0, description="joint states older than this make the arm's health report them lost, as the "
        "ROS 2 adapter's watchdog does (s; the joint_states_stale fault)")


class FakeShearsConfig(Strict):
    """The fake shears' referee: what counts as an organ between the blades."""

    cut_tolerance_m: float = Field(0.008, gt=0.0, le=0.05, description="blade centre to organ surface to cut (m)")


class BaseConfig(Strict):
    """Where the robot base stands (base_link in world)."""

    xyz_m: Vec3 = Field((0.0, -0.42, 0.50), description="base_link origin in world (m); cordon runs at y = 0")
    yaw_deg: float = Field(90.0, ge=-180.0, le=180.0, description="base_link x axis heading (deg from world x)")


class SimConfig(Strict):
    """The simulated vineyard and the kinematic fake."""

    seed: int = Field(0, ge=0, description="seed of the procedural vine and of every random choice")
    vine: str | None = Field(None, description="path of a YAML vine; null for a procedural vine")
    procedural: ProceduralVineConfig = ProceduralVineConfig()
    truth: TruthConfig = TruthConfig()
    expert: ExpertConfig = ExpertConfig()
    camera: CameraConfig = CameraConfig()
    depth_noise: DepthNoiseConfig = DepthNoiseConfig()
    arm: FakeArmConfig = FakeArmConfig()
    shears: FakeShearsConfig = FakeShearsConfig()
    base: BaseConfig = BaseConfig()
    realtime: bool = Field(False, description="pace the simulated clock to wall time")
    faults: list[str] = Field(default_factory=list, description="injected faults, e.g. 'shears_jam@p=0.2'")
