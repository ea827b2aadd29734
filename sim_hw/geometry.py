"""The simulated vine's geometry: tubes along polylines. The polyline math is ``perception.polyline``'s (one
module for both); ``point_at`` here blends the two vertices around ``s`` (``(1 - w) a + w b``), which is how every
simulated vine was generated and is kept so that a seed gives the same vine to the bit (``perception.polyline``
interpolates each coordinate with ``np.interp``, equal to within rounding)."""

from __future__ import annotations

import numpy as np

from perception.polyline import arc_lengths, tangent_at, value_at
from perception.polyline import closest_one as closest_on_polyline

__all__ = ["arc_lengths", "closest_on_polyline", "point_at", "tangent_at", "truncate", "tube_surface_points", "value_at"]


def point_at(points: np.ndarray, s: float) -> np.ndarray:
    """Point at arc length s along the polyline (clamped)."""
    cum = arc_lengths(points)
    if len(points) == 1 or s <= 0.0:
        return points[0].copy()
    if s >= cum[-1]:
        return points[-1].copy()
    i = int(np.searchsorted(cum, s, side="right") - 1)
    w = (s - cum[i]) / max(cum[i + 1] - cum[i], 1e-12)
    return (1 - w) * points[i] + w * points[i + 1]


def truncate(points: np.ndarray, values: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """The polyline (and its per-vertex values) from its start up to arc length s."""
    cum = arc_lengths(points)
    keep = cum < s
    pts = list(points[keep])
    vals = list(values[keep])
    pts.append(point_at(points, s))
    vals.append(float(np.interp(s, cum, values)))
    return np.array(pts), np.array(vals)


def tube_surface_points(points: np.ndarray, radii: np.ndarray, spacing: float) -> np.ndarray:
    """Points on the surface of the tube along a polyline with these radii, about ``spacing`` apart, (N, 3)."""
    cum = arc_lengths(points)
    ss = np.arange(0.0, cum[-1] + 1e-9, spacing)
    axis = np.column_stack([np.interp(ss, cum, points[:, k]) for k in range(3)])
    r = np.interp(ss, cum, radii)
    t = np.gradient(axis, axis=0) if len(axis) > 1 else np.array([[0.0, 0.0, 1.0]])
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    ref = np.where(np.abs(t[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(t, ref)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(t, u)
    n_ang = max(6, int(np.ceil(2 * np.pi * r.max() / spacing)))
    ang = np.linspace(0, 2 * np.pi, n_ang, endpoint=False)
    ring = (np.cos(ang)[None, :, None] * u[:, None, :] + np.sin(ang)[None, :, None] * w[:, None, :]) * r[:, None, None]
    return (axis[:, None, :] + ring).reshape(-1, 3)
