"""What a plausible vine is: the bounds every vine (a YAML file, or a procedural one) is checked against.

The bounds are generous around what the procedural generator (``sim_hw.procedural``, default
``sim.procedural``) draws: they catch a unit slip (radii in m, points in mm), a typo or a vine placed through
the ground or the robot, not an unusual but real plant. One place for all of them:

- ``ORGAN_BOUNDS``: radius (mm) and length (m) by organ class. The generator's range: cordon radius 17-35 mm
  (the trunk 1.15 x the cordon) and 1.3-2.3 m long with its trunk; arm 6-12 mm, up to 0.17 m; spur 4-8 mm, up to
  0.09 m; cane 0.9-10 mm (it tapers to half its base), up to 0.5 m; node 1.1-14 mm (1.4 x its cane), 1 cm long.
- ``ATTACH_RADII`` and ``ATTACH_SLACK_M``: an organ starts within ``ATTACH_RADII`` x its parent's radius there
  + ``ATTACH_SLACK_M`` of its parent's axis (the generator starts every organ on it).
- ``GROUND_Z_M``: no point of an organ's axis below the ground (world z = 0; the trunk starts on it).
- ``BASE_LINK_CLEARANCE_M`` and ``PLATFORM_TOLERANCE_M``: the vine's surface stays this far from base_link's
  origin, and its axis reaches no deeper than this into the platform the arm stands on (procedural canes that
  hang low lean on its front edge, up to 27 mm in with the default base). Checked where the robot's base is known
  (``sim_hw.world.check_clear_of_base``).
- ``FOLD_CLEARANCE_M``: the folded arm, where a mission starts, stands this far from any wood
  (``sim_hw.world.check_clear_of_arm``). Its first move is planned before any camera has seen the vine: a cane
  closer than this is met unseen (the robot was placed into the vine). The campaign's `refused` list names the
  procedural vines that come closer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_hw.geometry import closest_on_polyline, value_at


@dataclass(frozen=True)
class OrganBounds:
    """Plausible radius (mm, every point) and length (m) of one organ class."""

    min_radius_mm: float
    max_radius_mm: float
    max_length_m: float


ORGAN_BOUNDS: dict[str, OrganBounds] = {
    "cordon": OrganBounds(3.0, 60.0, 8.0),
    "arm": OrganBounds(1.5, 40.0, 1.0),
    "spur": OrganBounds(1.0, 30.0, 0.5),
    "cane": OrganBounds(0.5, 15.0, 3.0),
    "node": OrganBounds(0.5, 25.0, 0.1),
}
ATTACH_RADII = 2.0
ATTACH_SLACK_M = 0.02
GROUND_Z_M = 0.0
BASE_LINK_CLEARANCE_M = 0.10
PLATFORM_TOLERANCE_M = 0.05
FOLD_CLEARANCE_M = 0.02


def organ_problem(kind: str, points: np.ndarray, radii: np.ndarray, parent_points: np.ndarray | None = None,
                  parent_radii: np.ndarray | None = None) -> str | None:
    """What makes one organ implausible (a field, the value and the bound), or None. The organ's parent is given
    for every organ but a node (whose geometry is taken from its cane)."""
    b = ORGAN_BOUNDS[kind]
    r_mm = radii * 1000.0
    if r_mm.max() > b.max_radius_mm:
        return f"radius_mm: {r_mm.max():g} mm is beyond {b.max_radius_mm:g} mm (a {kind} is {b.min_radius_mm:g}-" \
               f"{b.max_radius_mm:g} mm)"
    if r_mm.min() < b.min_radius_mm:
        return f"radius_mm: {r_mm.min():g} mm is below {b.min_radius_mm:g} mm (a {kind} is {b.min_radius_mm:g}-" \
               f"{b.max_radius_mm:g} mm)"
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    if length > b.max_length_m:
        return f"points: length {length:.3f} m is beyond {b.max_length_m:g} m for a {kind} (points are in m)"
    z_min = float(points[:, 2].min())
    if z_min < GROUND_Z_M - 1e-9:
        return f"points: z {z_min:.3f} m is below the ground (z = {GROUND_Z_M:g} m)"
    if parent_points is not None and parent_radii is not None:
        s, d, _ = closest_on_polyline(parent_points, points[0])
        bound = ATTACH_RADII * float(value_at(parent_points, parent_radii, s)) + ATTACH_SLACK_M
        if d > bound:
            return f"points: starts {1000 * d:.0f} mm from its parent's axis, beyond {1000 * bound:.0f} mm " \
                   f"({ATTACH_RADII:g} x the parent's radius + {1000 * ATTACH_SLACK_M:g} mm)"
    return None
