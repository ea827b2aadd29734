"""Typed configuration of the robot model (section ``robot`` of the config file)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

Vec3 = tuple[float, float, float]
Joints7 = tuple[float, float, float, float, float, float, float]


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


class HandEyeConfig(Strict):
    """Pose of ``camera_color_optical_frame`` in ``end_effector_link`` (the hand-eye calibration)."""

    xyz_m: Vec3 = Field((0.0, -0.065, 0.06), description="translation (m)")
    rpy_rad: Vec3 = Field((0.0, 0.0, 0.0), description="roll, pitch, yaw (rad), URDF convention")


class ShearsConfig(Strict):
    """Shears geometry in ``end_effector_link`` and their actuation."""

    tcp_offset_m: float = Field(0.20, gt=0.05, lt=0.5, description="blade centre along the tool z axis (m)")
    body_length_m: float = Field(0.14, gt=0.0, lt=0.4, description="motor body length (m)")
    body_radius_m: float = Field(0.035, gt=0.0, lt=0.1, description="motor body radius (m)")
    blade_length_m: float = Field(0.075, gt=0.0, lt=0.2, description="blade length beyond the body (m)")
    max_cut_diameter_mm: float = Field(25.0, gt=0.0, le=60.0, description="largest organ the blades cut (mm)")
    actuation_s: float = Field(0.4, gt=0.0, le=5.0, description="time to close or open the blades (s)")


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
        (-0.9198, -0.7806, 1.5094, -2.2756, 0.287, -1.8459, 2.5464),
        description="camera at (-0.05, 0, 0.45) m in base_link looking along +x, 8.5 deg down, image upright",
    )
    fold: Joints7 = Field(
        (0.0, -0.34, 3.14, -2.54, 0.0, -0.87, 1.57),
        description="Kinova's Retract pose: shears folded over the base for travel",
    )


class RobotConfig(Strict):
    """The arm, its tool and camera."""

    hand_eye: HandEyeConfig = HandEyeConfig()
    shears: ShearsConfig = ShearsConfig()
    limits: LimitsConfig = LimitsConfig()
    named: NamedConfigurations = NamedConfigurations()
