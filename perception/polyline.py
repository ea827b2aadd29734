"""Polyline helpers for organ axes (pure numpy; ``perception`` cannot use ``sim_hw.geometry``).

A polyline is an ``(M, 3)`` array of vertices ordered from the organ's origin to its end; positions along it are
arc lengths ``s`` (m) from the first vertex.
"""

from __future__ import annotations

import numpy as np


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each vertex, starting at 0 (m)."""
    p = np.asarray(points, float).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros(len(p))
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def length(points: np.ndarray) -> float:
    """Total arc length (m)."""
    return float(arc_lengths(points)[-1]) if len(points) else 0.0


def point_at(points: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` (clamped to the polyline)."""
    p = np.asarray(points, float)
    cum = arc_lengths(p)
    return np.array([np.interp(s, cum, p[:, k]) for k in range(3)])


def points_at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The points at each arc length of ``s`` (clamped), (len(s), 3)."""
    p = np.asarray(points, float).reshape(-1, 3)
    cum = arc_lengths(p)
    s = np.asarray(s, float).reshape(-1)
    return np.column_stack([np.interp(s, cum, p[:, k]) for k in range(3)])


def tangents_at(points: np.ndarray, s: np.ndarray, span: float) -> np.ndarray:
    """Unit chord directions over ``[s - span, s + span]`` at each arc length of ``s`` (clamped to the ends)."""
    p = np.asarray(points, float).reshape(-1, 3)
    s = np.asarray(s, float).reshape(-1)
    if len(p) < 2:
        return np.tile([0.0, 0.0, 1.0], (len(s), 1))
    total = length(p)
    lo = np.clip(s - span, 0.0, max(total - 2 * span, 0.0))
    hi = np.clip(np.maximum(s + span, lo + 2 * span), 0.0, total)
    d = points_at(p, hi) - points_at(p, lo)
    n = np.linalg.norm(d, axis=1, keepdims=True)
    whole = unit(p[-1] - p[0])
    return np.where(n > 1e-12, d / np.maximum(n, 1e-12), whole[None, :])


def value_at(points: np.ndarray, values: np.ndarray, s: float) -> float:
    """Per-vertex values linearly interpolated at arc length ``s``; NaN vertices are skipped."""
    cum = arc_lengths(points)
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return float("nan")
    return float(np.interp(s, cum[ok], v[ok]))


def tangent_at(points: np.ndarray, s: float, span: float = 0.0) -> np.ndarray:
    """Unit direction of the polyline at ``s``; ``span`` > 0 takes the chord over ``[s - span, s + span]``."""
    p = np.asarray(points, float)
    if len(p) < 2:
        return np.array([0.0, 0.0, 1.0])
    if span > 0.0:
        d = point_at(p, s + span) - point_at(p, s - span)
    else:
        cum = arc_lengths(p)
        i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(p) - 2))
        d = p[i + 1] - p[i]
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        d = p[-1] - p[0]
        n = float(np.linalg.norm(d))
    return d / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])


def closest(points: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each query point: (arc length, distance, closest point) on the polyline (vectorised)."""
    p = np.asarray(points, float).reshape(-1, 3)
    q = np.asarray(queries, float).reshape(-1, 3)
    if len(p) == 1:
        d = np.linalg.norm(q - p[0], axis=1)
        return np.zeros(len(q)), d, np.repeat(p[:1], len(q), axis=0)
    a, ab = p[:-1], np.diff(p, axis=0)
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    w = np.clip(np.einsum("qij,ij->qi", q[:, None, :] - a[None], ab) / denom, 0.0, 1.0)  # (Q, S)
    c = a[None] + w[..., None] * ab[None]
    d = np.linalg.norm(c - q[:, None, :], axis=2)
    i = np.argmin(d, axis=1)
    rows = np.arange(len(q))
    cum = arc_lengths(p)
    s = cum[i] + w[rows, i] * np.sqrt(denom[i])
    return s, d[rows, i], c[rows, i]


def closest_one(points: np.ndarray, query: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(arc length, distance, closest point) of one query point."""
    s, d, c = closest(points, np.asarray(query, float).reshape(1, 3))
    return float(s[0]), float(d[0]), c[0]


def after(points: np.ndarray, s: float) -> np.ndarray:
    """The part of the polyline from arc length ``s`` on, starting at the interpolated point at ``s`` (the whole
    polyline for ``s <= 0``; its last point alone past its end)."""
    points = np.asarray(points, float)
    if s <= 0.0:
        return points
    cum = arc_lengths(points)
    keep = points[cum > s]
    return np.vstack([point_at(points, s)[None], keep]) if len(keep) else points[-1:].copy()


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """Vertices every ``step`` of arc length (both ends kept)."""
    p = np.asarray(points, float)
    total = length(p)
    if total <= 0.0 or len(p) < 2:
        return p.copy()
    n = max(1, int(np.ceil(total / step)))
    return points_at(p, np.linspace(0.0, total, n + 1))


def unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    """``v`` scaled to length 1 (``fallback`` or +z when it is zero)."""
    v = np.asarray(v, float)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return np.array([0.0, 0.0, 1.0]) if fallback is None else np.asarray(fallback, float)
    return v / n


def across(axis: np.ndarray, view: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to ``axis``, as perpendicular to ``view`` as possible (the 3D eq. 4.6)."""
    a = unit(axis)
    d = np.cross(a, unit(view))
    if np.linalg.norm(d) < 1e-6:  # looking along the organ: any perpendicular will do
        d = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    return unit(d)
