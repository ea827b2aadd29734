"""The plant graph from a fused cloud (thesis 4.2.1 in 3D): organs with axes, diameters and parentage.

``build_plant_graph(fusion, config, intrinsics=None) -> PlantGraph``:

1. **Instances** of the fused cloud become candidate organs; arms, spurs and canes seen in fewer than
   ``min_views`` views, nodes in fewer than ``min_node_views``, or with fewer than ``min_points`` points are
   segmentation false positives and are dropped (the oracle's, like the network's, do not repeat across views).
   Small groups of points away from an instance's main pieces (``outlier_link_m``, ``outlier_fraction``: the
   depth camera's flying pixels) are left out of it.
2. **Axis** of each elongated organ (``fit_axis``): the points are averaged on a coarse grid, the grid cells are
   joined by a minimum spanning tree, and the tree's longest path orders them from one end to the other (it
   follows bends, and the trunk-to-cordon elbow); the points are then binned by their arc length along that path
   and the bin centroids, lightly smoothed, are the axis. The camera only sees the front half of an organ, so the
   centroids sit in front of the true axis: with ``depth_bias_correction`` the axis moves back along the line of
   sight by pi/4 of the radius (the mean depth of a half-cylinder's visible surface seen frontally).
3. **Diameters** along the axis by the silhouette estimator (``measurements``).
4. **Parentage** (Table 4.2), growing up or down: arms, then spurs, then canes are attached to the allowed parent
   whose surface is closest to one of their two ends (where several come within ``attach_tie_m`` of that, the
   one closest to the organ's points near its end; an arm or spur within ``branch_preference_m`` of the
   cordon's gap wins over the cordon; an organ in line with its parent's hidden tip, touching the parent's
   ``tip_extension_m`` with one end and the parent lower down with the other, grows from the lower end:
   ``_prefer_seen_end``); that end becomes the origin, and the axis is extended to
   the parent's axis (the organ's origin is where it grows from, as in the simulated vine). A child farther than
   ``attach_tolerance_m`` from every allowed parent stays unattached (``graph.unattached``). A cane piece that
   starts within ``join_gap_m`` of the end of an attached cane, in line with it, continues that cane (a cane seen
   in two pieces behind an occluder).
   An organ still away from every parent (its base hidden) grows from the parent its axis, extended straight
   back by at most ``reach_back_m``, runs into.
5. **Nodes** go to the cane whose surface outside its parent is closest to their centre (within
   ``node_tolerance_m``; ``node_gap``); among canes side by side (within ``node_tie_m`` of the closest), to the
   one whose swelling the node's visible surface fits (``node_misfit``); a node on an unattached cane piece is
   left out. A node at the very base of its cane (its centre projects within ``node_base_margin_m`` of where
   the cane leaves its parent) is one of the buds crowded there (the cane's base buds, or a blind bud on the
   parent's wood, Table 4.7's node false positive), not a count node, and is left out too. Sorted along
   the cane; nodes closer than ``node_merge_m`` along one cane are merged.

The graph is validated before it is returned; with no cordon instance at all ``PlantGraphError`` is raised.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree, shortest_path
from scipy.spatial import cKDTree

from perception import polyline as pl
from perception.fusion import FusedInstance, FusionResult, VineCloud
from perception.junction import junction_emergence
from perception.measurements import diameter_profile, leave_s
from perception.plant_types import ALLOWED_PARENTS, Organ, PlantGraph, PlantGraphError
from perception.rules_config import PlantGraphConfig, VigourConfig
from perception.types import CameraIntrinsics

ELONGATED = ("cordon", "arm", "spur", "cane")
MAX_SKELETON_CELLS = 1500
MAX_FIT_POINTS = 4000  # the axis is fitted on an even subsample of at most this many points


# ---------------------------------------------------------------------------------------------- axis fitting
def _cell_means(points: np.ndarray, voxel: float) -> np.ndarray:
    keys = np.floor(points / voxel).astype(np.int64)
    _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inv, points)
    return sums / counts[:, None]


def _longest_path(nodes: np.ndarray) -> np.ndarray:
    """Indices of the longest path of the Euclidean minimum spanning tree of ``nodes`` (in order)."""
    n = len(nodes)
    if n == 1:
        return np.array([0])
    d = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
    mst = minimum_spanning_tree(csr_matrix(d + 1e-12 * (d == 0) - np.diag(np.full(n, 1e-12))))
    tree = mst + mst.T
    dist = shortest_path(tree, directed=False, indices=0)
    a = int(np.argmax(np.where(np.isfinite(dist), dist, -1)))
    dist_a, pred = shortest_path(tree, directed=False, indices=a, return_predecessors=True)
    b = int(np.argmax(np.where(np.isfinite(dist_a), dist_a, -1)))
    path = [b]
    while path[-1] != a and pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    return np.array(path[::-1])


def main_components(points: np.ndarray, link_m: float, fraction: float) -> np.ndarray:
    """Boolean mask of the points in the main pieces of an instance: points closer than ``link_m`` are linked, and
    the connected pieces holding at least ``fraction`` of the largest piece's points are kept. A depth camera's
    flying pixels (a mask pixel whose depth is the background's, or mixed across an edge) land centimetres off
    the organ in small groups; one of them makes the fitted axis run out to it."""
    p = np.asarray(points, float)
    n = len(p)
    if n < 3:
        return np.ones(n, bool)
    labels = _linked_pieces(p, link_m)
    sizes = np.bincount(labels)
    return sizes[labels] >= fraction * sizes.max()


_CELL_OFFSETS = sorted((d for d in itertools.product(range(-2, 3), repeat=3) if d > (0, 0, 0)),
                       key=lambda d: (sum(v * v for v in d), d))  # a cell's neighbours within the link, half of them


def _linked_pieces(p: np.ndarray, link_m: float) -> np.ndarray:
    """Labels of the connected pieces of the points, two points linked when no farther apart than ``link_m``.

    The points of a cube of side link / sqrt(3) are all linked (its diagonal is the link), so a dense cloud is
    solved on its occupied cubes: two cubes at most two apart along each axis join when any pair of their points
    is linked (a nearest-neighbour query), asked only of cubes not yet joined, nearest offsets first. A sparse
    cloud, a few points a cube, is solved on its linked pairs directly. Both give the same pieces."""
    n = len(p)
    side = link_m / math.sqrt(3.0)
    keys = np.floor((p - p.min(axis=0)) / side).astype(np.int64) + 2  # >= 2: an offset of -2 stays >= 0
    cells, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    m = len(cells)
    if m * 8 > n:
        pairs = cKDTree(p).query_pairs(link_m, output_type="ndarray")
        adj = csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else csr_matrix((n, n))
        return connected_components(adj, directed=False)[1]
    base = int(cells.max()) + 3
    codes = (cells[:, 0] * base + cells[:, 1]) * base + cells[:, 2]  # increasing: the rows are sorted
    order = np.argsort(inv, kind="stable")
    bounds = np.searchsorted(inv[order], np.arange(m + 1))
    trees: dict[int, cKDTree] = {}
    linked_a: list[int] = []
    linked_b: list[int] = []
    labels = np.arange(m)
    for dx, dy, dz in _CELL_OFFSETS:
        want = codes + (dx * base + dy) * base + dz
        j = np.minimum(np.searchsorted(codes, want), m - 1)
        a = np.flatnonzero((codes[j] == want) & (labels != labels[j]))
        if not len(a):
            continue
        parent: dict[int, int] = {}

        def root(x: int, parent: dict[int, int] = parent) -> int:
            while x in parent:
                x = parent[x]
            return x

        for ai, bi in zip(a.tolist(), j[a].tolist(), strict=True):
            ra, rb = root(int(labels[ai])), root(int(labels[bi]))
            if ra == rb:
                continue
            if ai not in trees:
                trees[ai] = cKDTree(p[order[bounds[ai]:bounds[ai + 1]]])
            dist, _ = trees[ai].query(p[order[bounds[bi]:bounds[bi + 1]]], k=1, distance_upper_bound=link_m)
            if np.isfinite(dist).any():
                parent[rb] = ra
                linked_a.append(ai)
                linked_b.append(bi)
        adj = csr_matrix((np.ones(len(linked_a)), (linked_a, linked_b)), shape=(m, m))
        labels = connected_components(adj, directed=False)[1]
    return labels[inv]


def thickness_hint(points: np.ndarray, samples: int = 40, radius: float = 0.03) -> float:
    """A rough organ width (m) from local principal spreads: 2 sqrt(3) x the second local standard deviation."""
    p = np.asarray(points, float)
    if len(p) < 6:
        return 0.0
    tree = cKDTree(p)
    pick = np.linspace(0, len(p) - 1, min(samples, len(p))).astype(int)
    widths = []
    for i in pick:
        nb = tree.query_ball_point(p[i], radius)
        if len(nb) < 6:
            continue
        q = p[nb] - p[nb].mean(axis=0)
        ev = np.sort(np.linalg.eigvalsh(q.T @ q / len(q)))[::-1]
        widths.append(2.0 * np.sqrt(3.0 * max(ev[1], 0.0)))
    return float(np.median(widths)) if widths else 0.0


def _local_linear(t: np.ndarray, p: np.ndarray, at: np.ndarray, h: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Local linear regression of the points ``p`` on their parameter ``t`` at ``at`` (tricube weights of
    bandwidth ``h``): (positions, slopes, whether each fit is posed: ``at`` lies within one weighted standard
    deviation of its points' mean parameter, not extrapolated from points on one side of it; whether any point
    lies within ``h``; the weighted mean parameter and position of those points)."""
    u = np.abs(at[:, None] - t[None, :]) / h
    w = np.where(u < 1.0, (1.0 - u**3) ** 3, 0.0)  # (A, N)
    empty = w.sum(axis=1) < 1e-9
    w[empty] = 1.0 / np.maximum(1e-12, np.abs(at[empty, None] - t[None, :]))  # far from every point: nearest ones
    sw = w.sum(axis=1)
    mt = (w @ t) / sw
    mp = (w @ p) / sw[:, None]
    dt = t[None, :] - mt[:, None]
    var = np.einsum("an,an->a", w, dt * dt) / sw
    cov = np.einsum("an,and->ad", w * dt, p[None, :, :] - mp[:, None, :]) / sw[:, None]
    slope = np.where(var[:, None] > 1e-12, cov / np.maximum(var, 1e-12)[:, None], 0.0)
    posed = ~empty & (np.abs(at - mt) <= np.sqrt(np.maximum(var, 0.0)))
    return mp + slope * (at - mt)[:, None], slope, posed, ~empty, mt, mp


def _smooth_axis(t: np.ndarray, p: np.ndarray, step: float, h: float, one_sided: bool = False,
                 tolerance: float = 0.0) -> np.ndarray:
    """The axis sampled every ``step`` over the points' parameter range. Within ``h`` of either end the local fit
    is extrapolated from ``h`` inside: an organ's tips are partly hidden (by its parent, by the frame's edge), so
    their cross-sections are one-sided and would pull a local fit sideways. ``one_sided``: interpolate where a fit
    has its points on one side only and its extrapolation lies more than ``tolerance`` bandwidths off the
    interpolated course (below)."""
    lo, hi = float(t.min()), float(t.max())
    n = max(2, int(np.ceil((hi - lo) / step)) + 1)
    at = np.linspace(lo, hi, n)
    if hi - lo <= 2.0 * h:  # short: one straight line through the points
        c = p.mean(axis=0)
        _, _, vt = np.linalg.svd(p - c, full_matrices=False)
        d = vt[0] if float(np.dot(vt[0], p[np.argmax(t)] - p[np.argmin(t)])) >= 0 else -vt[0]
        tm = float(np.mean(t))
        return c[None, :] + d[None, :] * (at - tm)[:, None]
    inner = np.clip(at, lo + h, hi - h)
    pos, slope, posed, near, mt, mp = _local_linear(t, p, inner, h)
    out = pos + slope * (at - inner)[:, None]
    # Beside a stretch hidden in every view, longer than the bandwidth, the points within h lie on one side (or
    # one stray point on the other): a local line through the few of them nearest the gap (a sliver of surface)
    # has an ill-defined slope, and its extrapolation runs centimetres off (the next pass, parametrised on it,
    # folds the axis back on itself). There the axis is interpolated instead, straight between the posed fits and
    # the mean points of those one-sided neighbourhoods (a small group seen alone, the cane's base below a hidden
    # stretch, keeps its place on the axis). Only where the two disagree by more than ``tolerance`` bandwidths (h is
    # about 1.5 organ widths): elsewhere the one-sided fit is kept, the interpolation being no better there.
    bad = ~posed
    if one_sided and bad.any():
        at_t = np.concatenate([inner[posed], mt[bad & near]])
        at_p = np.vstack([pos[posed], mp[bad & near]])
        at_t, first = np.unique(np.round(at_t, 9), return_index=True)
        at_p = at_p[first]
        if len(at_t) >= 2:
            idx = np.flatnonzero(bad)
            line = _interpolate(at[idx], at_t, at_p, h)
            off = np.linalg.norm(out[idx] - line, axis=1) > tolerance * h
            run = np.cumsum(np.r_[True, np.diff(idx) > 1])  # runs of consecutive one-sided fits: each as a whole
            swap = np.isin(run, run[off])
            out[idx[swap]] = line[swap]
    return out


def _interpolate(x: np.ndarray, xp: np.ndarray, fp: np.ndarray, span: float) -> np.ndarray:
    """Piecewise linear through the points ``fp`` at increasing ``xp``; beyond either end, straight on along the
    chord from that end to the first point at least ``span`` inside (or the far end)."""
    out = np.column_stack([np.interp(x, xp, fp[:, d]) for d in range(fp.shape[1])])
    for end, sign in ((0, -1.0), (len(xp) - 1, 1.0)):
        beyond = (x < xp[0]) if sign < 0 else (x > xp[-1])
        if not beyond.any():
            continue
        inside = np.flatnonzero(np.abs(xp - xp[end]) >= span)
        k = (inside[0] if sign < 0 else inside[-1]) if len(inside) else (len(xp) - 1 - end)
        g = (fp[end] - fp[k]) / (xp[end] - xp[k])
        out[beyond] = fp[end] + g * (x[beyond] - xp[end])[:, None]
    return out


def fit_axis(points: np.ndarray, voxel: float, step: float, bandwidth: float | None = None,
             one_sided: bool = False, one_sided_tolerance: float = 0.0) -> np.ndarray:
    """An axis polyline through an elongated point set (module docstring, step 2); at least 2 vertices.

    The points are parametrised by their arc length along the longest path of the spanning tree of their grid
    cells, then the axis is a local linear regression of the points on that parameter (bandwidth ``bandwidth``,
    default ``2 step``), refined once on its own parametrisation; ``one_sided``: interpolated where a fit has its
    points on one side only and its extrapolation runs more than ``one_sided_tolerance`` bandwidths off
    (``PlantGraphConfig.axis_interpolate_one_sided``, ``axis_one_sided_tolerance``). The direction of the result (which
    end comes first) is arbitrary; parentage orients it.
    """
    p = np.asarray(points, float).reshape(-1, 3)
    if len(p) < 2:
        raise ValueError("fit_axis: needs at least 2 points")
    if len(p) > MAX_FIT_POINTS:
        p = p[np.linspace(0, len(p) - 1, MAX_FIT_POINTS).astype(int)]
    cells = _cell_means(p, voxel)
    while len(cells) > MAX_SKELETON_CELLS:
        voxel *= 1.5
        cells = _cell_means(p, voxel)
    path = cells[_longest_path(cells)]
    if len(path) < 2 or pl.length(path) < 1e-6:  # a blob: its principal direction
        c = p.mean(axis=0)
        _, _, vt = np.linalg.svd(p - c, full_matrices=False)
        t = p @ vt[0] - c @ vt[0]
        return np.array([c + vt[0] * t.min(), c + vt[0] * t.max()])
    h = bandwidth or 2.0 * step
    axis = path
    for _ in range(2):
        t, _, _ = pl.closest(axis, p)
        new = _smooth_axis(t, p, step, h, one_sided, one_sided_tolerance)
        if pl.length(new) < 1e-6:
            break
        axis = new
    return axis


# ---------------------------------------------------------------------------------------------- helpers
def _line_of_sight(fusion: FusionResult) -> tuple[dict[int, np.ndarray], np.ndarray]:
    cams = {v.view: np.asarray(v.T_base_camera, float) for v in fusion.registration.views
            if v.accepted and v.T_base_camera is not None}
    if not cams:
        return {}, np.array([1.0, 0.0, 0.0])
    z = np.mean([T[:3, 2] for T in cams.values()], axis=0)
    return cams, pl.unit(z)


def _surface_gap(parent: Organ, p: np.ndarray) -> tuple[float, float]:
    """(gap between ``p`` and the parent's surface, arc length of the closest axis point) (m): ``surface_gaps`` of one
    point."""
    gaps, s = surface_gaps(parent, np.asarray(p, float).reshape(1, 3))
    return float(gaps[0]), float(s[0])


def origin_on_parent(axis: np.ndarray, parent: Organ, back_m: float = 0.06, min_angle_deg: float = 15.0,
                     lead_m: float = 0.015) -> tuple[float, np.ndarray]:
    """Where an organ whose visible axis is ``axis`` grows from ``parent``: (arc length along the parent, point).

    The camera sees a child only once it leaves its parent's body, so its visible start lies above where it grows
    from. Its first ``lead_m`` are extended backwards (up to ``back_m``) to the closest approach with the parent's
    axis; when the child runs within ``min_angle_deg`` of the parent's direction that approach is ill-defined and
    the visible start is projected on the parent's axis instead.
    """
    o = axis[0]
    s_proj, _, c_proj = parent.closest(o)
    t_in = pl.unit(pl.point_at(axis, min(lead_m, pl.length(axis))) - o)
    t_par = parent.tangent_at(s_proj, span=0.01)
    angle = np.degrees(np.arccos(np.clip(abs(float(t_in @ t_par)), 0.0, 1.0)))
    if angle < min_angle_deg:
        return s_proj, c_proj
    line = o[None, :] - np.linspace(0.0, back_m, 41)[:, None] * t_in[None, :]
    s, d, c = pl.closest(parent.axis, line)
    k = int(np.argmin(d))
    r = parent.diameter_at(float(s[k])) / 2.0
    if not np.isfinite(r) or d[k] > r:
        return s_proj, c_proj
    return float(s[k]), c[k]


def extended(parent: Organ, length_m: float) -> Organ:
    """A copy of an arm or spur whose axis goes on ``length_m`` past its seen end, along its end direction: the
    canes growing at its tip hide the tip, so the seen axis stops short of where they grow from."""
    if parent.class_name not in ("arm", "spur") or length_m <= 0.0 or len(parent.axis) < 2:
        return parent
    t = parent.tangent_at(parent.length, span=0.01)
    axis = np.vstack([parent.axis, parent.end + t * length_m])
    return Organ(parent.id, parent.class_name, axis, np.concatenate([parent.diameters, parent.diameters[-1:]]),
                 parent.parent, parent.parent_s, parent.base_s)


def _attach(child: Organ, parent: Organ, cfg: PlantGraphConfig) -> None:
    """Make ``child`` grow from ``parent``: origin on the parent's axis, ``parent_s``, ``base_s`` and ``emerge_s``
    set (``set_base``). A child growing past the seen end of its parent (within ``tip_extension_m``) extends the
    parent to where it grows."""
    s, c = origin_on_parent(child.axis, extended(parent, cfg.tip_extension_m))
    if s > parent.length + 1e-4:
        parent.axis = np.vstack([parent.axis, c])
        parent.diameters = np.concatenate([parent.diameters, parent.diameters[-1:]])
        s = parent.length
    d = float(np.linalg.norm(c - child.origin))
    if d > 1e-4:
        child.axis = np.vstack([c, child.axis])
        child.diameters = np.concatenate([[child.diameters[0]], child.diameters])
    child.parent = parent.id
    child.parent_s = s
    set_base(child, parent, cfg)


def set_base(child: Organ, parent: Organ, cfg: PlantGraphConfig | None = None) -> None:
    """``base_s`` (where the child's axis leaves the parent's surface, along the child) and ``emerge_s`` (where
    along the parent the child emerges).

    ``emerge_s`` is where the axis' exit point projects on the parent's axis (the only cue without ``cfg``: a graph
    of known geometry); with ``cfg.emerge_window_m`` > 0 and a child with cloud points, it is averaged
    (``emerge_seen_weight`` on the second) with where the child is *seen* to emerge (``visible_emergence``, which
    may lie up to ``tip_extension_m`` past the parent's seen end: its tip is hidden by the canes growing there).
    Near the parent the child's axis is extrapolated back along a direction a few degrees off, and where the two
    run at a shallow angle a degree moves the exit point by millimetres along the parent; the seen base has errors
    of its own (a cane behind its spur is seen to start higher). The mean of the two is the better of the three
    (``docs/rules.md``, "Where an organ emerges"). With ``cfg.junction_window_m`` > 0 a cane on a spur or an arm
    emerges where the junction model puts it (``junction.junction_emergence``: a cylinder fitted to each organ's
    points at the junction), where its points allow the fit; the cues' mean is its fallback. With
    ``cfg.junction_moves_base`` its ``base_s`` moves with it, to where the model's axis leaves the parent's wood
    (the base-bud cut, the vigour window and the base bud's margin start there)."""
    r = np.where(np.isfinite(parent.diameters), parent.diameters / 2.0, parent.radius)
    child.base_s = leave_s(child.axis, parent.axis, r)
    child.base_point = None
    child.emerge_s = max(child.parent_s, parent.closest(child.point_at(child.base_s))[0])
    if cfg is None:
        return
    reach = extended(parent, cfg.tip_extension_m)
    seen = (visible_emergence(child, reach, cfg.emerge_window_m, cfg.emerge_gap_m)
            if cfg.emerge_window_m > 0.0 and cfg.emerge_seen_weight > 0.0 else None)
    if seen is not None:
        w = cfg.emerge_seen_weight
        child.emerge_s = (1.0 - w) * child.emerge_s + w * float(np.clip(seen, child.parent_s, reach.length))
    if cfg.junction_window_m > 0.0 and child.class_name == "cane" and parent.class_name in ("spur", "arm"):
        model = junction_emergence(child, reach, parent.points, child.emerge_s, cfg.junction_window_m,
                                   cfg.junction_parent_window_m, cfg.junction_min_points, cfg.junction_max_misfit_m,
                                   cfg.junction_fit_parent_radius, cfg.junction_fit_child_radius,
                                   cfg.junction_min_angle_deg)
        if model is not None:
            child.emerge_s = float(np.clip(model.emerge_s, 0.0, reach.length))
            child.base_point = np.asarray(model.exit, float).copy()
            if cfg.junction_moves_base:
                child.base_s = child.closest(model.exit)[0]


def visible_emergence(child: Organ, parent: Organ, window_m: float, gap_m: float) -> float | None:
    """Where along ``parent`` the child is seen to emerge (m): the median, projected on the parent's axis, of the
    child's points within ``window_m`` (along the child's axis) of its lowest seen point. None when the child has
    no points, or when its lowest seen point lies more than ``gap_m`` outside the parent's surface (its base is
    hidden: what is seen first is higher up)."""
    if len(child.points) == 0 or len(child.axis) < 2 or len(parent.axis) < 2:
        return None
    s_child, _, _ = pl.closest(child.axis, child.points)
    low = child.points[s_child <= float(np.min(s_child)) + window_m]
    gaps, s_par = surface_gaps(parent, low)
    if float(np.min(gaps)) > gap_m:
        return None
    return float(np.median(s_par))


def surface_gaps(parent: Organ, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(gap between each point and the parent's surface, arc length of its closest axis point) (m); the radius is
    0 where the parent's diameters are unknown."""
    s_par, d, _ = pl.closest(parent.axis, points)
    known = np.isfinite(parent.diameters)
    r = (np.interp(s_par, pl.arc_lengths(parent.axis)[known], parent.diameters[known] / 2.0) if known.any()
         else np.zeros(len(s_par)))
    return d - r, s_par


def _reverse(o: Organ) -> None:
    o.axis = o.axis[::-1].copy()
    o.diameters = o.diameters[::-1].copy()


# ---------------------------------------------------------------------------------------------- the builder
def build_plant_graph(fusion: FusionResult, config: PlantGraphConfig | None = None,
                      intrinsics: CameraIntrinsics | None = None, vigour: VigourConfig | None = None,
                      up: np.ndarray | None = None) -> PlantGraph:
    """The plant graph of a fused scan (module docstring); ``intrinsics`` (the cameras') let diameters be measured
    on the points' rays with the edge loss put back; ``up`` is base_link's z unless given."""
    cfg = config or PlantGraphConfig()
    vcfg = vigour or VigourConfig()
    cams, view = _line_of_sight(fusion)
    graph = PlantGraph({}, up=np.array([0.0, 0.0, 1.0]) if up is None else up, view=view, cameras=cams,
                       focal_px=float(intrinsics.fx) if intrinsics is not None else None)
    candidates = _candidates(fusion, graph, cfg)
    if not candidates["cordon"]:
        raise PlantGraphError("plant graph: the fused cloud has no cordon instance (a pruning region grows from one)")
    _place_cordons(graph, candidates["cordon"], cfg, vcfg, view)
    loose = _attach_branches(graph, candidates, cfg, vcfg, view)
    _place_nodes(graph, candidates["node"], cfg, loose)
    graph.validate()
    return graph


def _candidates(fusion: FusionResult, graph: PlantGraph, cfg: PlantGraphConfig) -> dict[str, list[Organ]]:
    """The fused instances as candidate organs by class (points, fitted axis); those seen too little go to unattached."""
    cloud = fusion.cloud
    order = np.argsort(cloud.instance, kind="stable")
    sorted_inst = cloud.instance[order]
    candidates: dict[str, list[Organ]] = {c: [] for c in ALLOWED_PARENTS}
    for inst in fusion.instances:
        lo, hi = np.searchsorted(sorted_inst, [inst.id, inst.id + 1])
        idx = order[lo:hi]
        cls = inst.class_name
        reason = _skip_reason(inst, idx, cfg)
        if reason:
            graph.unattached.append({"instance": inst.id, "class": cls, "reason": reason})
            continue
        candidates[cls].append(_candidate_organ(inst, idx, cloud, cfg))
    return candidates


def _skip_reason(inst: FusedInstance, idx: np.ndarray, cfg: PlantGraphConfig) -> str | None:
    """Why a fused instance is no candidate organ (too few views or points for its class), or None when it is one."""
    cls = inst.class_name
    min_views = cfg.min_node_views if cls == "node" else cfg.min_views
    min_points = max(3, cfg.min_points // 3) if cls == "node" else cfg.min_points
    reason = None
    if len(inst.views) < min_views and cls != "cordon":
        reason = f"seen in {len(inst.views)} view(s), fewer than {min_views}"
    elif len(idx) < min_points:
        reason = f"{len(idx)} points, fewer than {min_points}"
    return reason


def _candidate_organ(inst: FusedInstance, idx: np.ndarray, cloud: VineCloud, cfg: PlantGraphConfig) -> Organ:
    """A fused instance's candidate organ: its points less outliers and its axis (a node's centre, else the fitted skeleton)."""
    cls = inst.class_name
    if cfg.outlier_fraction > 0.0:
        idx = idx[main_components(cloud.points[idx], cfg.outlier_link_m, cfg.outlier_fraction)]
    pts = cloud.points[idx]
    organ = Organ(inst.id, cls, np.zeros((1, 3)), points=pts, point_views=cloud.view[idx], instances=(inst.id,),
                  score=float(inst.score), views=len(inst.views))
    if cls == "node":
        organ.axis = pts.mean(axis=0, keepdims=True)
    else:
        hint = thickness_hint(pts)
        voxel = max(cfg.skeleton_voxel_m, 0.8 * hint)
        step = max(cfg.axis_step_m, 0.5 * hint)
        h = max(2.0 * step, (cfg.cordon_bandwidth_widths if cls == "cordon" else cfg.bandwidth_widths) * hint)
        organ.axis = fit_axis(pts, voxel, step, h, cfg.axis_interpolate_one_sided, cfg.axis_one_sided_tolerance)
    organ.diameters = np.full(len(organ.axis), np.nan)
    return organ


def _finish_geometry(o: Organ, graph: PlantGraph, cfg: PlantGraphConfig, vcfg: VigourConfig, view: np.ndarray) -> None:
    """An organ's diameters (the cordon's one robust width) and its axis moved back by the depth bias of a front-only view."""
    o.diameters = diameter_profile(o, graph, vcfg)
    if o.class_name == "cordon" and np.isfinite(o.diameters).any():  # roots hide its top: one robust width
        o.diameters = np.full(len(o.diameters), float(np.nanmedian(o.diameters)))
    if cfg.depth_bias_correction and np.isfinite(o.diameters).any():
        o.axis = o.axis + view[None, :] * (np.pi / 4.0) * np.where(np.isfinite(o.diameters), o.diameters / 2.0,
                                                                    0.0)[:, None]


def _place_cordons(graph: PlantGraph, cordons: list[Organ], cfg: PlantGraphConfig, vcfg: VigourConfig,
                   view: np.ndarray) -> None:
    """The cordons into the graph, each running along the row, and the row set to their mean horizontal direction."""
    for o in cordons:
        _finish_geometry(o, graph, cfg, vcfg, view)
        if o.axis[-1] @ graph.row < o.axis[0] @ graph.row:
            _reverse(o)
        graph.organs[o.id] = o
    # The row runs along the cordon(s): their mean horizontal direction.
    dirs = [pl.unit(o.end - o.origin) for o in cordons if o.length > 0.05]
    if dirs:
        d = np.sum([v * np.sign(v @ dirs[0]) for v in dirs], axis=0)
        d = d - graph.up * float(d @ graph.up)
        if np.linalg.norm(d) > 1e-6:
            graph.row = pl.unit(d)


def _attach_branches(graph: PlantGraph, candidates: dict[str, list[Organ]], cfg: PlantGraphConfig,
                     vcfg: VigourConfig, view: np.ndarray) -> list[Organ]:
    """Arms, spurs, then canes onto their allowed parents; returns the cane pieces left unattached (their nodes stay off)."""
    loose: list[Organ] = []
    for cls in ("arm", "spur", "cane"):
        parents = [p for p in graph.organs.values() if p.class_name in ALLOWED_PARENTS[cls]]
        pending = _attach_to_nearest(graph, candidates[cls], parents, cfg, vcfg, view)
        if cls == "cane":
            pending = _join_pieces(graph, pending, cfg)
        pending = _attach_by_line(graph, pending, parents, cfg)
        if cls == "cane":
            loose = [o for o, _ in pending]
        for o, best in pending:
            why = "no allowed parent" if best is None else (
                f"origin {best[0]:.3f} m from the surface of the nearest allowed parent ({best[2].class_name} {best[2].id})")
            graph.unattached.append({"instance": o.id, "class": cls, "reason": why})
    return loose


def _attach_to_nearest(graph: PlantGraph, organs: list[Organ], parents: list[Organ], cfg: PlantGraphConfig,
                       vcfg: VigourConfig, view: np.ndarray) -> list:
    """Each organ onto the allowed parent its end meets within attach_tolerance_m; returns the rest as (organ, best)."""
    pending = []
    for o in organs:
        _finish_geometry(o, graph, cfg, vcfg, view)
        best = choose_parent(o, parents, cfg)
        if best is None or best[0] > cfg.attach_tolerance_m:
            pending.append((o, best))
            continue
        if best[1] == 1:
            _reverse(o)
        _attach(o, best[2], cfg)
        graph.organs[o.id] = o
    return pending


def choose_parent(o: Organ, parents: list[Organ], cfg: PlantGraphConfig) -> tuple[float, int, Organ] | None:
    """(gap, end, parent): the allowed parent whose surface is closest to one of the organ's two axis ends (0: its
    first vertex, 1: its last), with the ties broken by its points (``_break_tie``) and the cordon giving way to
    a branch about as close (``_prefer_branch``); None without parents. The caller checks the gap against
    ``attach_tolerance_m``."""
    best = None
    ends: list[tuple[float, int, Organ]] = []
    for end in (0, 1):
        q = o.axis[0] if end == 0 else o.axis[-1]
        for par in parents:
            gap, _ = _surface_gap(extended(par, cfg.tip_extension_m), q)
            ends.append((gap, end, par))
            if best is None or gap < best[0]:
                best = (gap, end, par)
    if best is None:
        return None
    best = _prefer_seen_end(o, best, cfg)
    best = _break_tie(o, best, ends, cfg)
    if best[2].class_name == "cordon":
        best = _prefer_branch(o, best, parents, cfg)
    return best


def _prefer_seen_end(o: Organ, best: tuple[float, int, Organ], cfg: PlantGraphConfig) -> tuple[float, int, Organ]:
    """``best`` (gap, end, parent), or the organ's other end when ``best``'s end meets the parent past its seen end
    (on its tip extension, ``tip_extension_m``) and the other end meets it too (within ``attach_tolerance_m``),
    lower along it: the organ then carries on from the parent's seen end in line with it (a spur at its arm's
    tip) and grows from the lower end, away from the parent's base. The extension's surface takes the parent's end
    radius, so the far end of an organ in line with it can lie deeper inside than the end that grows from it."""
    _, end, par = best
    if cfg.tip_extension_m <= 0.0 or len(par.axis) < 2:
        return best
    reach = extended(par, cfg.tip_extension_m)
    s_here = _surface_gap(reach, o.axis[0] if end == 0 else o.axis[-1])[1]
    if s_here <= par.length + 1e-9:
        return best
    g_there, s_there = _surface_gap(reach, o.axis[-1] if end == 0 else o.axis[0])
    if g_there > cfg.attach_tolerance_m or s_there >= s_here:
        return best
    return g_there, 1 - end, par


def points_gap(o: Organ, end: int, parent: Organ, window_m: float) -> float:
    """The smallest gap (m) between ``parent``'s surface and the organ's points within ``window_m`` (along its axis)
    of its ``end`` (0: first vertex, 1: last); inf when it has no points there."""
    if len(o.points) == 0 or len(o.axis) < 2 or len(parent.axis) < 2:
        return float("inf")
    s, _, _ = pl.closest(o.axis, o.points)
    near = o.points[s <= window_m] if end == 0 else o.points[s >= o.length - window_m]
    if len(near) == 0:
        return float("inf")
    return float(np.min(surface_gaps(parent, near)[0]))


def _break_tie(o: Organ, best: tuple, ends: list[tuple], cfg: PlantGraphConfig) -> tuple:
    """``best`` (gap, end, parent), or, when other parents come within ``attach_tie_m`` of its gap at the same axis
    end (and within ``attach_tolerance_m``), the one of them closest to the organ's own points near that end
    (``points_gap`` over ``emerge_window_m``). Which end the organ grows from stays the axis' choice (a short
    spur lying along its arm has points near the arm at both ends). At a junction of several organs the fitted
    axis' last centimetre is the least certain part of it (a thick cane's end cells spread across its section,
    and the fit may hook sideways); the points themselves show which surface the organ leaves."""
    if cfg.attach_tie_m <= 0.0 or cfg.emerge_window_m <= 0.0:
        return best
    near = [e for e in ends if e[1] == best[1] and e[0] <= min(best[0] + cfg.attach_tie_m, cfg.attach_tolerance_m)]
    if len({e[2].id for e in near}) < 2:
        return best
    scored = [(points_gap(o, e[1], extended(e[2], cfg.tip_extension_m), cfg.emerge_window_m), k) for k, e in enumerate(near)]
    return near[min(scored)[1]]


def _prefer_branch(o: Organ, best: tuple, parents: list[Organ], cfg: PlantGraphConfig) -> tuple:
    """``best`` (gap, end, cordon) or, when an arm or spur comes within ``branch_preference_m`` of that gap at one
    of ``o``'s ends (and within ``attach_tolerance_m``), that one: at a region's base the cordon's thick wood lies
    within millimetres of every organ's start, and organs straight from the cordon are the exception."""
    alt = None
    for end in (0, 1):
        q = o.axis[0] if end == 0 else o.axis[-1]
        for par in parents:
            if par.class_name == "cordon":
                continue
            gap, _ = _surface_gap(extended(par, cfg.tip_extension_m), q)
            if gap <= min(best[0] + cfg.branch_preference_m, cfg.attach_tolerance_m) and (alt is None or gap < alt[0]):
                alt = (gap, end, par)
    return best if alt is None else alt


def line_reach(o: Organ, end: int, parent: Organ, reach_m: float, lead_m: float = 0.015) -> float | None:
    """How far (m) the organ's axis, extended straight back out of its ``end`` (0: first vertex, 1: last) along
    its direction there, runs before it meets ``parent``'s surface; None when it does not within ``reach_m``."""
    axis = o.axis if end == 0 else o.axis[::-1]
    if len(axis) < 2 or pl.length(axis) < 1e-6:
        return None
    q = axis[0]
    t = pl.unit(q - pl.point_at(axis, min(lead_m, pl.length(axis))))
    steps = np.linspace(0.0, reach_m, 31)
    line = q[None, :] + steps[:, None] * t[None, :]
    s, d, _ = pl.closest(parent.axis, line)
    r = np.array([parent.diameter_at(float(v)) / 2.0 for v in s])
    r = np.where(np.isfinite(r), r, parent.radius)
    hit = np.flatnonzero(d <= r)
    return float(steps[hit[0]]) if hit.size else None


def _attach_by_line(graph: PlantGraph, pending: list, parents: list[Organ], cfg: PlantGraphConfig) -> list:
    """Attach organs whose visible piece starts away from every allowed parent (its base hidden: behind a
    neighbour, missed by the segmenter in most views) to the parent their axis, extended straight back out of
    one end by at most ``reach_back_m``, runs into (the shortest such extension)."""
    if cfg.reach_back_m <= 0.0:
        return pending
    left = []
    for o, best in pending:
        pick = None
        for end in (0, 1):
            for par in parents:
                d = line_reach(o, end, extended(par, cfg.tip_extension_m), cfg.reach_back_m)
                if d is not None and (pick is None or d < pick[0]):
                    pick = (d, end, par)
        if pick is None:
            left.append((o, best))
            continue
        if pick[1] == 1:
            _reverse(o)
        _attach(o, pick[2], cfg)
        graph.organs[o.id] = o
        graph.warnings.append(f"{o.class_name} {o.id}: its base is hidden; it grows from {pick[2].class_name} "
                              f"{pick[2].id}, {pick[0]:.3f} m back along its axis")
    return left


def _join_pieces(graph: PlantGraph, pending: list, cfg: PlantGraphConfig) -> list:
    """Append unattached cane pieces to the attached cane they continue (module docstring, step 4)."""
    changed = True
    left = list(pending)
    while changed and left:
        changed = False
        for item in list(left):
            o = item[0]
            for cane in [c for c in graph.organs.values() if c.class_name == "cane"]:
                t_end = cane.tangent_at(cane.length, span=0.02)
                for end in (0, 1):
                    q = o.axis[0] if end == 0 else o.axis[-1]
                    gap = q - cane.end
                    if np.linalg.norm(gap) > cfg.join_gap_m:
                        continue
                    piece = o.axis if end == 0 else o.axis[::-1]
                    t_piece = pl.unit(piece[min(len(piece) - 1, 2)] - piece[0])
                    ang = np.degrees(np.arccos(np.clip(t_end @ t_piece, -1.0, 1.0)))
                    ahead = float(gap @ t_end) > -0.01
                    if ang > cfg.join_angle_deg or not ahead:
                        continue
                    diam = o.diameters if end == 0 else o.diameters[::-1]
                    cane.axis = np.vstack([cane.axis, piece])
                    cane.diameters = np.concatenate([cane.diameters, diam])
                    cane.points = np.vstack([cane.points, o.points])
                    cane.point_views = np.concatenate([cane.point_views, o.point_views])
                    cane.instances = cane.instances + o.instances
                    cane.views = max(cane.views, o.views)
                    graph.warnings.append(f"cane instance {o.id} continues cane {cane.id} (joined)")
                    left.remove(item)
                    changed = True
                    break
                if changed:
                    break
            if changed:
                break
    return left


def _emerged_axis(cane: Organ) -> np.ndarray:
    """The part of a cane's axis outside its parent's wood (from ``base_s`` on): where its nodes can be."""
    if cane.base_s <= 1e-6 or cane.base_s >= cane.length:
        return cane.axis
    cum = pl.arc_lengths(cane.axis)
    return np.vstack([cane.point_at(cane.base_s), cane.axis[cum > cane.base_s]])


def node_gap(cane: Organ, centre: np.ndarray) -> tuple[float, float]:
    """(gap between a node's centre and the surface of ``cane`` outside its parent, the node's arc length along
    the cane) (m). The gap is measured to the emerged part of the axis, so a node at a neighbour cane's base
    (which lies inside the common parent) does not look close to it, and with the cane's median radius: the
    diameters near the base are widened by the parent and the neighbours growing there."""
    part = _emerged_axis(cane)
    s_part, d, _ = pl.closest_one(part, centre)
    s = s_part + (cane.base_s if part is not cane.axis else 0.0)
    return d - cane.radius, s


def node_misfit(node_centre: np.ndarray, cane: Organ, s: float, view: np.ndarray, swell: float) -> float:
    """How far (m) a node's centre lies from where the centre of its visible points would be were it a swelling
    of ``cane`` at ``s``: a swelling of ``swell`` x the cane's radius R, of which the cameras see the front half,
    whose points average pi/4 of R in front of the axis (along the line of sight ``view``). Of two canes side by
    side, or one behind the other, the node's own fits; the other's axis lies beside or behind it."""
    predicted = cane.point_at(s) - view * (np.pi / 4.0) * swell * cane.radius
    return float(np.linalg.norm(np.asarray(node_centre, float) - predicted))


def _base_bud(graph: PlantGraph, cane: Organ, s: float, cfg: PlantGraphConfig) -> Organ | None:
    """The cane's parent when a node at arc length ``s`` along the cane sits at the cane's base (within
    ``node_base_margin_m`` of ``base_s``): a bud crowded where the cane leaves its parent (its base buds, or a
    blind bud on the parent's wood, Table 4.7's node false positive), not a count node."""
    if cane.parent is None or s >= cane.base_s + cfg.node_base_margin_m:
        return None
    return graph.organs[cane.parent]


def _place_nodes(graph: PlantGraph, nodes: list[Organ], cfg: PlantGraphConfig, others: Sequence[Organ] = ()) -> None:
    """Nodes onto canes (module docstring, step 5). A node is a swelling of its own cane's surface: it goes to
    the cane whose surface, outside its parent, is closest to its centre (``node_gap``), within
    ``node_tolerance_m``. ``others``: cane pieces that did not make it into the graph (unattached); a node
    closest to one of them belongs to that cane and is left out, not given to a neighbour. Where several canes
    come within ``node_tie_m`` of the closest (canes of one spur start side by side, and a thick cane's node
    swelling engulfs a thin neighbour), the node goes to the one whose swelling it fits (``node_misfit``)."""
    canes = [c for c in graph.organs.values() if c.class_name == "cane"]
    per_cane: dict[int, list[tuple[float, Organ]]] = {}
    for n in nodes:
        centre = n.axis[0]
        best = _node_cane(centre, canes, graph, cfg)
        piece = _nearest_piece(centre, others, cfg)
        if piece is not None and (best is None or piece[0] < best[0]):
            graph.unattached.append({"instance": n.id, "class": "node",
                                     "reason": f"on the unattached cane piece {piece[1].id}"})
            continue
        if best is None or best[0] > cfg.node_tolerance_m:
            graph.unattached.append({"instance": n.id, "class": "node", "reason": "no cane within node_tolerance_m"
                                     if best is None else f"{best[0]:.3f} m from the surface of cane {best[2].id}"})
            continue
        on_parent = _base_bud(graph, best[2], best[1], cfg)
        if on_parent is not None:
            graph.unattached.append({"instance": n.id, "class": "node", "reason": f"a bud at the base of cane "
                                     f"{best[2].id}, where it leaves {on_parent.class_name} {on_parent.id}: not a "
                                     "count node"})
            continue
        per_cane.setdefault(best[2].id, []).append((best[1], n))
    for cid, items in per_cane.items():
        cane = graph.organs[cid]
        items.sort(key=lambda x: x[0])
        for g in _node_groups(items, cfg.node_merge_m):
            _place_node_group(graph, cane, cid, g)


def _node_cane(centre: np.ndarray, canes: list[Organ], graph: PlantGraph,
               cfg: PlantGraphConfig) -> tuple[float, float, Organ] | None:
    """(gap, s, cane) a node is a swelling of: the closest cane surface, or among near ties the one its swelling fits."""
    best = None
    fits = []
    for c in canes:
        gap, s = node_gap(c, centre)
        if s > c.length + cfg.node_tolerance_m:
            continue
        fits.append((gap, s, c))
        if best is None or gap < best[0]:
            best = (gap, s, c)
    near = [f for f in fits if f[0] <= best[0] + cfg.node_tie_m] if best is not None else []
    if len(near) > 1:  # canes side by side: the one the node's visible surface fits
        best = min(near, key=lambda f: node_misfit(centre, f[2], f[1], graph.view, cfg.node_swell))
    return best


def _nearest_piece(centre: np.ndarray, others: Sequence[Organ], cfg: PlantGraphConfig) -> tuple[float, Organ] | None:
    """(gap, piece) of the unattached cane piece closest to a node's centre within node_tolerance_m, or None."""
    piece = None
    for o in others:
        if len(o.axis) < 2:
            continue
        _, d, _ = pl.closest_one(o.axis, centre)
        gap = d - o.radius
        if gap <= cfg.node_tolerance_m and (piece is None or gap < piece[0]):
            piece = (gap, o)
    return piece


def _node_groups(items: list[tuple[float, Organ]], merge_m: float) -> list[list[tuple[float, Organ]]]:
    """A cane's sorted (s, node) items grouped where consecutive ones lie within merge_m: the pieces of one node."""
    groups: list[list[tuple[float, Organ]]] = []
    for s, n in items:
        if groups and s - groups[-1][-1][0] < merge_m:
            groups[-1].append((s, n))
        else:
            groups.append([(s, n)])
    return groups


def _place_node_group(graph: PlantGraph, cane: Organ, cid: int, g: list[tuple[float, Organ]]) -> None:
    """One node from a group of pieces on a cane (merged into the first), placed on its axis at their weighted arc length."""
    s = float(np.average([x[0] for x in g], weights=[len(x[1].points) for x in g]))
    keep = g[0][1]
    if len(g) > 1:
        keep.points = np.vstack([x[1].points for x in g])
        keep.point_views = np.concatenate([x[1].point_views for x in g])
        keep.instances = tuple(i for x in g for i in x[1].instances)
        keep.views = max(x[1].views for x in g)
        graph.warnings.append(f"node instances {list(keep.instances)} on cane {cid} merged (one node)")
    t = cane.tangent_at(s)
    pc = cane.point_at(s)
    keep.axis = np.array([pc - 0.004 * t, pc + 0.004 * t])
    keep.diameters = np.full(2, cane.diameter_at(s) * 1.4 if np.isfinite(cane.diameter_at(s)) else np.nan)
    keep.parent = cid
    keep.parent_s = s
    keep.base_s = 0.0
    graph.organs[keep.id] = keep


def graph_from_organs(organs: list[Organ] | dict[int, Organ], up: np.ndarray | None = None, row: np.ndarray | None = None,
                      view: np.ndarray | None = None) -> PlantGraph:
    """A validated ``PlantGraph`` from organs with known geometry (built by hand, or from a simulated vine's truth).

    Every organ with a parent (except nodes) gets its ``base_s``: where its axis leaves the parent's surface
    (the parent's diameters, or its median when unknown). Nodes keep their ``parent_s``.
    """
    items = organs.values() if isinstance(organs, dict) else organs
    by_id: dict[int, Organ] = {}
    for o in items:
        if o.id in by_id:
            raise PlantGraphError(f"organ {o.id}: the id is used twice")
        by_id[o.id] = o
    kwargs: dict[str, Any] = {k: v for k, v in (("up", up), ("row", row), ("view", view)) if v is not None}
    graph = PlantGraph(by_id, **kwargs)
    graph.validate()
    for o in by_id.values():
        if o.parent is not None and o.class_name != "node":
            set_base(o, by_id[o.parent])
    return graph
