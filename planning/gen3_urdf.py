"""The Gen3 7-DoF URDF with the pruning shears and the wrist D405, written from Kinova's table.

The kinematic numbers are those of ``ros2_kortex/kortex_description/arms/gen3/7dof/urdf/gen3_macro.xacro``
(see ``shared/reference/gen3.md`` section 1a). Joints 1, 3, 5 and 7 are written as ``revolute`` with limits
of +-2 pi (Kinova's ``use_external_cable:=true`` variant): the shears carry a cable, so the planner must
not wind the wrist indefinitely, and every joint keeps one coordinate in pinocchio.

Collision geometry is one cylinder per link, from the link origin to the next joint origin; the
collision world treats each link cylinder (``*_capsule``) as a capsule of the same radius (conservative at the
joints). The shears (motor body, head, the tapered jaws) come from ``planning.shears_model``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planning.config import ShearsConfig
from planning.shears_model import tool_primitives


@dataclass(frozen=True)
class JointSpec:
    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    lower: float | None  # None: fixed joint
    upper: float | None
    velocity: float | None
    effort: float | None


TWO_PI = 2.0 * math.pi

# Kinova's table (gen3.md 1a); limits are the URDF ones after ros2_kortex PR #241.
GEN3_JOINTS: tuple[JointSpec, ...] = (
    JointSpec("joint_1", "base_link", "shoulder_link", (0.0, 0.0, 0.15643),
              (3.1416, 2.7629e-18, -4.9305e-36), -TWO_PI, TWO_PI, 1.3963, 39.0),
    JointSpec("joint_2", "shoulder_link", "half_arm_1_link", (0.0, 0.005375, -0.12838),
              (1.5708, 2.1343e-17, -1.1102e-16), -2.24, 2.24, 1.3963, 39.0),
    JointSpec("joint_3", "half_arm_1_link", "half_arm_2_link", (0.0, -0.21038, -0.006375),
              (-1.5708, 1.2326e-32, -2.9122e-16), -TWO_PI, TWO_PI, 1.3963, 39.0),
    JointSpec("joint_4", "half_arm_2_link", "forearm_link", (0.0, 0.006375, -0.21038),
              (1.5708, -6.6954e-17, -1.6653e-16), -2.57, 2.57, 1.3963, 39.0),
    JointSpec("joint_5", "forearm_link", "spherical_wrist_1_link", (0.0, -0.20843, -0.006375),
              (-1.5708, 2.2204e-16, -6.373e-17), -TWO_PI, TWO_PI, 1.2218, 9.0),
    JointSpec("joint_6", "spherical_wrist_1_link", "spherical_wrist_2_link", (0.0, 0.00017505, -0.10593),
              (1.5708, 9.2076e-28, -8.2157e-15), -2.09, 2.09, 1.2218, 9.0),
    JointSpec("joint_7", "spherical_wrist_2_link", "bracelet_link", (0.0, -0.10593, -0.00017505),
              (-1.5708, -5.5511e-17, 9.6396e-17), -TWO_PI, TWO_PI, 1.2218, 9.0),
    JointSpec("end_effector", "bracelet_link", "end_effector_link", (0.0, 0.0, -0.061525),
              (3.14159265358979, 1.0994e-32, 0.0), None, None, None, None),
)

# Capsule radius (m) of each arm link, from the link origin to the next joint origin.
LINK_RADII: dict[str, float] = {
    "base_link": 0.052,
    "shoulder_link": 0.050,
    "half_arm_1_link": 0.046,
    "half_arm_2_link": 0.046,
    "forearm_link": 0.042,
    "spherical_wrist_1_link": 0.040,
    "spherical_wrist_2_link": 0.040,
    "bracelet_link": 0.042,
}


@dataclass(frozen=True)
class ToolSpec:
    """The shears (their configured description) and the camera mount, in ``end_effector_link`` (m, rad)."""

    shears: ShearsConfig = field(default_factory=ShearsConfig)
    hand_eye_xyz: tuple[float, float, float] = (0.0, -0.065, 0.06)
    hand_eye_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _f(v: float) -> str:
    # 12 decimals (a picometre): the last bits of a computed length differ between numpy builds, the file must not
    return repr(round(float(v), 12) + 0.0)


def _v(xs: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(_f(x) for x in xs)


def _cylinder_between(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float], float]:
    """Origin, rpy and length of a URDF cylinder (axis z) spanning the segment a-b."""
    d = b - a
    length = float(np.linalg.norm(d))
    mid = (a + b) / 2.0
    if length < 1e-9:
        return mid, (0.0, 0.0, 0.0), 0.0
    z = d / length
    # rpy such that R @ [0,0,1] = z: pitch about y, then yaw about z.
    pitch = math.atan2(math.hypot(z[0], z[1]), z[2])
    yaw = math.atan2(z[1], z[0])
    return mid, (0.0, pitch, yaw), length


def gen3_urdf(tool: ToolSpec | None = None, name: str = "gen3_shears") -> str:
    """Return the URDF text of the Gen3 with shears and D405 for the given tool geometry."""
    tool = tool or ToolSpec()
    links: list[str] = []
    joints: list[str] = []
    next_origin: dict[str, np.ndarray] = {j.parent: np.array(j.xyz) for j in GEN3_JOINTS}

    def link(name: str, collision: str = "") -> str:
        return f'  <link name="{name}">\n{collision}  </link>\n'

    for lname, radius in LINK_RADII.items():
        mid, rpy, length = _cylinder_between(np.zeros(3), next_origin[lname])
        coll = (
            f'    <collision name="{lname}_capsule">\n'
            f'      <origin xyz="{_v(mid)}" rpy="{_v(rpy)}"/>\n'
            f'      <geometry><cylinder radius="{_f(radius)}" length="{_f(length)}"/></geometry>\n'
            f"    </collision>\n"
        )
        links.append(link(lname, coll))
    for j in GEN3_JOINTS:
        if j.lower is None:
            joints.append(
                f'  <joint name="{j.name}" type="fixed">\n'
                f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>\n'
                f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>\n  </joint>\n'
            )
        else:
            assert j.upper is not None and j.velocity is not None and j.effort is not None  # a revolute joint has them all
            joints.append(
                f'  <joint name="{j.name}" type="revolute">\n'
                f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>\n'
                f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>\n'
                f'    <axis xyz="0 0 1"/>\n'
                f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" '
                f'velocity="{_f(j.velocity)}" effort="{_f(j.effort)}"/>\n  </joint>\n'
            )
    links.append(link("end_effector_link"))

    # Shears: the motor body, the head and the jaws' boxes (planning/shears_model.py); the organ to cut runs along
    # tcp y through the opening, between the blade (+x) and the hook (-x).
    shears_coll = ""
    for p in tool_primitives(tool.shears):
        geometry = (f'<box size="{_v(p.dims)}"/>' if p.shape == "box"
                    else f'<cylinder radius="{_f(p.dims[0])}" length="{_f(p.dims[1])}"/>')
        shears_coll += (
            f'    <collision name="{p.name}">\n'
            f'      <origin xyz="{_v(p.xyz)}" rpy="0 0 0"/>\n'
            f"      <geometry>{geometry}</geometry>\n"
            f"    </collision>\n"
        )
    links.append(link("shears_link", shears_coll))
    joints.append(
        '  <joint name="shears_mount" type="fixed">\n'
        '    <parent link="end_effector_link"/>\n    <child link="shears_link"/>\n'
        '    <origin xyz="0 0 0" rpy="0 0 0"/>\n  </joint>\n'
    )
    links.append(link("shears_tcp"))
    joints.append(
        '  <joint name="shears_tcp_joint" type="fixed">\n'
        '    <parent link="end_effector_link"/>\n    <child link="shears_tcp"/>\n'
        f'    <origin xyz="{_v((0.0, 0.0, tool.shears.tcp_offset_m))}" rpy="0 0 0"/>\n  </joint>\n'
    )
    cam_coll = (
        '    <collision name="d405_body">\n'
        '      <origin xyz="0 0 -0.0115" rpy="0 0 0"/>\n'
        '      <geometry><box size="0.042 0.042 0.023"/></geometry>\n'
        "    </collision>\n"
    )
    links.append(link("camera_color_optical_frame", cam_coll))
    joints.append(
        '  <joint name="camera_color_optical_joint" type="fixed">\n'
        '    <parent link="end_effector_link"/>\n    <child link="camera_color_optical_frame"/>\n'
        f'    <origin xyz="{_v(tool.hand_eye_xyz)}" rpy="{_v(tool.hand_eye_rpy)}"/>\n  </joint>\n'
    )
    return (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by planning/gen3_urdf.py from Kinova's gen3_macro.xacro numbers; do not edit. -->\n"
        f'<robot name="{name}">\n' + "".join(links) + "".join(joints) + "</robot>\n"
    )


if __name__ == "__main__":  # pragma: no cover - regenerates the shipped default URDF
    import pathlib

    out = pathlib.Path(__file__).with_name("urdf") / "gen3_shears.urdf"
    out.write_text(gen3_urdf())
    print(f"wrote {out}")
