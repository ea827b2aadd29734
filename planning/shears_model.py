"""The shears' collision primitives from their configured description (``robot.shears``, shears.md section 1).

In ``end_effector_link``: x across the opening, y along the pivot bolt, z along the tool axis toward the tips. The
motor body is a cylinder from the mount to the head, the head a box behind the pivot, each jaw a tapered plate from
the pivot beside the opening, modelled as boxes as wide as the plate at each box's root end (they cover it). The
cutting blade lies on +x, the hook on -x, both centred on the blade plane (y = 0): the bypass offset of a few
millimetres between them is left out. The URDF generator writes these; the planner and the referee read them back
from the robot model, so all three see one tool.
"""

from __future__ import annotations

from dataclasses import dataclass

from planning.config import JawConfig, ShearsConfig

BLADE, HOOK = "shears_blade", "shears_hook"
BODY, HEAD = "shears_body", "shears_head"


def is_jaw(body_name: str) -> bool:
    """Whether a collision body is part of a jaw (the blade or the hook): the parts that may touch wood."""
    return body_name.startswith((BLADE, HOOK))


@dataclass(frozen=True)
class ToolPrimitive:
    """One collision primitive of the shears in ``end_effector_link``: a ``box`` (size x y z) or a ``cylinder``
    (radius, length) along z, centred at ``xyz``."""

    name: str
    shape: str
    xyz: tuple[float, float, float]
    dims: tuple[float, ...]


def _jaw(name: str, jaw: JawConfig, side: float, shears: ShearsConfig) -> list[ToolPrimitive]:
    n = shears.jaw_segments
    step = jaw.length_m / n
    out = []
    for k in range(n):
        width = jaw.root_width_m + (jaw.tip_width_m - jaw.root_width_m) * k / n
        x = side * (shears.opening_m / 2.0 + width / 2.0)
        z = shears.pivot_z_m + (k + 0.5) * step
        out.append(ToolPrimitive(f"{name}_{k}", "box", (x, 0.0, z), (width, jaw.thickness_m, step)))
    return out


def tool_primitives(shears: ShearsConfig) -> list[ToolPrimitive]:
    """The motor body, the head (when it has a length) and the jaws' boxes, blade first."""
    out = [ToolPrimitive(BODY, "cylinder", (0.0, 0.0, shears.body_length_m / 2.0),
                         (shears.body_radius_m, shears.body_length_m))]
    if shears.head_length_m > 0.0 and shears.head_width_m > 0.0 and shears.head_thickness_m > 0.0:
        out.append(ToolPrimitive(HEAD, "box", (0.0, 0.0, shears.pivot_z_m - shears.head_length_m / 2.0),
                                 (shears.head_width_m, shears.head_thickness_m, shears.head_length_m)))
    return out + _jaw(BLADE, shears.blade, 1.0, shears) + _jaw(HOOK, shears.hook, -1.0, shears)
