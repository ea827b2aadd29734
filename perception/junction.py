"""Where an organ grows out of its parent, from two local cylinders fitted to their points (the junction model).

A cane leaves its spur or arm at a shallow angle, and near the junction each organ is seen from one side only:
the parent's far side is hidden under a thick cane, the cane's underside merges into the parent. The axes fitted
through the seen points (``plant_graph.fit_axis``) are pulled towards what shows, and where two axes meet at 20-30
degrees a millimetre sideways moves their crossing by several along the parent: a thick cane's emergence came out
15-24 mm low and its second cut below it (``docs/rules.md``, "Where an organ emerges").

Both organs are round. Near the junction each is a cylinder, and a cylinder's axis is fixed by a fraction of its
surface: ``fit_cylinder_axis`` finds the line whose distance to the points is the radius (a robust least-squares
fit, started at the fitted axis). The child's radius is its measured diameter's; the parent's may be fitted too
(``fit_parent_radius``): its measured diameters are small wherever canes hide its far side. The child's cylinder
is fitted to its points just above its lowest seen one, the parent's to its points just below the current
estimate of the emergence; the emergence is where the child's axis line leaves the parent's cylinder, projected on the parent's
axis polyline (so it is an arc length of the parent as the rest of the graph sees it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from perception import polyline as pl
from perception.plant_types import Organ

#: The robust loss' scale (m): a point farther than this off the cylinder's surface (a mixed pixel, a neighbour's
#: point labelled as the organ, depth noise) weighs less than linearly.
LOSS_SCALE_M = 0.001


def fit_cylinder_axis(points: np.ndarray, c0: np.ndarray, t0: np.ndarray, radius: float, fit_radius: bool = False
                      ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The axis (point, unit direction) of the cylinder of ``radius`` through ``points``, started at the line
    ``c0`` + s ``t0`` (the line moves across itself and tilts until the points' distances to it are the radius),
    the median distance of the points from its surface (m) and the radius (m; fitted too, from ``radius``, with
    ``fit_radius``)."""
    p = np.asarray(points, float).reshape(-1, 3)
    t0 = pl.unit(np.asarray(t0, float))
    helper = np.array([1.0, 0.0, 0.0]) if abs(t0[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = pl.unit(np.cross(t0, helper))
    v = np.cross(t0, u)

    def line(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return c0 + x[0] * u + x[1] * v, pl.unit(t0 + x[2] * u + x[3] * v)

    def residuals(x: np.ndarray) -> np.ndarray:
        c, t = line(x)
        w = p - c
        return np.linalg.norm(w - (w @ t)[:, None] * t[None, :], axis=1) - (x[4] if fit_radius else radius)

    x0 = np.array([0.0, 0.0, 0.0, 0.0, radius]) if fit_radius else np.zeros(4)
    sol = least_squares(residuals, x0, loss="soft_l1", f_scale=LOSS_SCALE_M)
    c, t = line(sol.x)
    return c, t, float(np.median(np.abs(residuals(sol.x)))), float(sol.x[4]) if fit_radius else radius


class Junction(NamedTuple):
    """Where the child's fitted axis leaves the parent's fitted cylinder: along the parent (arc length of its axis
    polyline, m) and as a point (base_link, m), the child's base."""

    emerge_s: float
    exit: np.ndarray


def _median_radius(o: Organ, upto_m: float | None = None) -> float | None:
    d = np.asarray(o.diameters, float)
    known = np.isfinite(d)
    if upto_m is not None:
        near = known & (pl.arc_lengths(o.axis) <= upto_m)
        known = near if near.any() else known
    return float(np.median(d[known])) / 2.0 if known.any() else None


def junction_emergence(child: Organ, parent: Organ, parent_points: np.ndarray, around_s: float, child_window_m: float,
                       parent_window_m: float, min_points: int, max_misfit_m: float = np.inf,
                       fit_parent_radius: bool = False, fit_child_radius: bool = False,
                       min_angle_deg: float = 0.0) -> Junction | None:
    """Where along ``parent`` (arc length, m) the axis of ``child`` leaves the parent's wood, and the point where it
    does, by the junction model (module docstring); None when either organ has fewer than ``min_points`` points
    in its window, a radius is unknown, the child's axis line does not pass within the parent's radius of the
    parent's axis, either cylinder misfits its points by more than ``max_misfit_m`` (their median distance
    from its surface: depth noise and mixed pixels the size of the radius leave the fit free to slide), or the two
    axes cross at less than ``min_angle_deg`` (nearly parallel, the exit point is ill-conditioned: an error e
    sideways moves it by e / sin(angle) along the child, 11 e at 5 deg, and where the child's line grazes the
    parent's cylinder whether it leaves it at all, and so an exit centimetres up the child or none, flips with
    far less).

    The child's cylinder: its points within ``child_window_m`` (along its axis) of its lowest seen point, of its
    median radius over its first 6 cm. The parent's: ``parent_points`` (its cloud points; ``parent`` may be an
    ``extended`` copy without them) whose projection on its axis lies within ``parent_window_m`` below
    ``around_s`` (the emergence as estimated without the model), of the parent's median radius (its far side is
    hidden under the canes at its top, so its diameters there are measured small), or with ``fit_parent_radius``
    fitted from that median (and kept within half and twice it); with ``fit_child_radius`` the child's radius is
    fitted likewise (a cane's first centimetres merge with its parent's wood in the cloud and its measured
    diameters there come out large)."""
    pts = np.asarray(parent_points, float).reshape(-1, 3)
    if len(child.points) < min_points or len(pts) < min_points or len(child.axis) < 2 or len(parent.axis) < 2:
        return None
    r_parent = r_median = _median_radius(parent)
    s_child, _, _ = pl.closest(child.axis, child.points)
    s_low = float(np.min(s_child))
    r_child = _median_radius(child, s_low + 0.06)
    low = child.points[s_child <= s_low + child_window_m]
    if r_parent is None or r_child is None or len(low) < min_points:
        return None
    assert r_median is not None  # the same value as r_parent
    r_child_median = r_child
    c_child, t_child, misfit, r_child = fit_cylinder_axis(low, child.point_at(s_low + 0.5 * child_window_m),
                                                          child.point_at(s_low + child_window_m) - child.point_at(s_low),
                                                          r_child, fit_child_radius)
    if misfit > max_misfit_m or not 0.5 * r_child_median <= r_child <= 2.0 * r_child_median:
        return None
    if t_child @ (child.end - child.origin) < 0.0:
        t_child = -t_child
    s_par, _, _ = pl.closest(parent.axis, pts)
    a, b = around_s - parent_window_m, around_s
    near = pts[(s_par >= a) & (s_par <= b)]
    if len(near) < min_points:
        return None
    a, b = max(0.0, a), min(parent.length, b)
    if b - a < 1e-3:
        return None
    c_par, t_par, misfit, r_parent = fit_cylinder_axis(near, parent.point_at(0.5 * (a + b)),
                                                       parent.point_at(b) - parent.point_at(a), r_parent, fit_parent_radius)
    if misfit > max_misfit_m or not 0.5 * r_median <= r_parent <= 2.0 * r_median:
        return None
    if abs(float(t_child @ t_par)) > np.cos(np.radians(min_angle_deg)):
        return None
    # Along the child's line, from 10 cm behind the fitted stretch to 5 cm past it: the closest approach to the
    # parent's axis, then the first point from there on at the parent's radius.
    lam = np.linspace(-0.1, 0.05, 1501)
    line = c_child[None, :] + lam[:, None] * t_child[None, :]
    w = line - c_par
    d = np.linalg.norm(w - (w @ t_par)[:, None] * t_par[None, :], axis=1)
    k = int(np.argmin(d))
    if d[k] > r_parent:
        return None
    out = np.flatnonzero(d[k:] >= r_parent)
    if not out.size:
        return None
    exit_point = line[k + out[0]]
    return Junction(float(parent.closest(exit_point)[0]), exit_point)
