"""Small polyline helpers used by the simulated vine."""

from __future__ import annotations

import numpy as np


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each polyline vertex, starting at 0."""
    if len(points) < 2:
        return np.zeros(len(points))
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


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


def value_at(points: np.ndarray, values: np.ndarray, s: float) -> float:
    """Linear interpolation of per-vertex values at arc length s."""
    cum = arc_lengths(points)
    return float(np.interp(s, cum, values))


def tangent_at(points: np.ndarray, s: float) -> np.ndarray:
    cum = arc_lengths(points)
    if len(points) < 2:
        return np.array([0.0, 0.0, 1.0])
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(points) - 2))
    d = points[i + 1] - points[i]
    n = np.linalg.norm(d)
    return d / n if n > 0 else np.array([0.0, 0.0, 1.0])


def closest_on_polyline(points: np.ndarray, p: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(arc length, distance, closest point) of the polyline point nearest to p."""
    if len(points) == 1:
        return 0.0, float(np.linalg.norm(p - points[0])), points[0].copy()
    a, b = points[:-1], points[1:]
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    w = np.clip(np.einsum("ij,ij->i", p - a, ab) / denom, 0.0, 1.0)
    c = a + w[:, None] * ab
    d = np.linalg.norm(c - p, axis=1)
    i = int(np.argmin(d))
    cum = arc_lengths(points)
    return float(cum[i] + w[i] * np.sqrt(denom[i])), float(d[i]), c[i]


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
