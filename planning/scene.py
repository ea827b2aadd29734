"""The planning scene a mission builds up: static obstacles plus what perception has seen.

Three layers of perceived voxels: ``detect`` (the depth of the detect frames: coarse and noisy, but it covers
the whole vine), ``fused`` (the surface each scanned region's views agree on, ``planning.surface``) and ``hidden``
(the wood no camera saw: the plant model's backs of the organs a scan saw the front of). When a region's fused
cloud arrives, the detect voxels around that region are replaced by it: those near a surface the scan saw, and those
in space the scan's views looked through (``seen_through``). Each layer's spheres get their own padding
(``padding_m``): the scanned surface is a few times more accurate than the detect depth or the model. The static
world's row keep-out (the trunks' plane under the wire, ``CollisionWorld.add_row_keepout``) loses the cells the views
have seen through (``see``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from core.observers import Observers
from planning.collision import CollisionWorld
from planning.config import PlanningConfig

LAYERS = ("fused", "hidden", "detect")  # where layers fill the same voxel, the first one's centroid is the scene's


def _empty() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, 3), np.int64), np.zeros((0, 3))


@dataclass(frozen=True)
class DepthView:
    """A depth image (m, 0 where there is none) with its pinhole intrinsics and camera pose (base_link;
    ``camera_color_optical_frame``: z forward, x right, y down)."""

    depth_m: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    T_base_camera: np.ndarray


def _view_depths(points: np.ndarray, views: Sequence[DepthView], min_depth_m: float, max_depth_m: float):
    """Per view: (in view, the point's depth along the camera axis, the view's depth at its pixel; 0: none)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    for v in views:
        Ti = np.linalg.inv(np.asarray(v.T_base_camera, float))
        c = pts @ Ti[:3, :3].T + Ti[:3, 3]
        z = c[:, 2]
        ok = (z >= min_depth_m) & (z <= max_depth_m)
        h, w = v.depth_m.shape
        u = np.full(len(pts), -1)
        r = np.full(len(pts), -1)
        u[ok] = np.floor(v.fx * c[ok, 0] / z[ok] + v.cx).astype(int)
        r[ok] = np.floor(v.fy * c[ok, 1] / z[ok] + v.cy).astype(int)
        ok &= (u >= 0) & (u < w) & (r >= 0) & (r < h)
        d = np.zeros(len(pts))
        d[ok] = v.depth_m[r[ok], u[ok]]
        d[~np.isfinite(d)] = 0.0
        yield ok, z, d


def seen_through(points: np.ndarray, views: Sequence[DepthView], min_depth_m: float, max_depth_m: float,
                 margin_m: float) -> np.ndarray:
    """(N,) int: how many views looked at each point and found it empty or on their surface: inside the image,
    between ``min_depth_m`` and ``max_depth_m`` from the camera, and the view's depth at the pixel reaches at least
    to ``margin_m`` before the point (no return at all counts: nothing within the depth range was there, as a
    depth camera reports open sky). A point behind a surface the view saw in front of it is not seen."""
    out = np.zeros(len(np.asarray(points).reshape(-1, 3)), int)
    for ok, z, d in _view_depths(points, views, min_depth_m, max_depth_m):
        out += ok & ((d <= 0.0) | (d >= z - margin_m))
    return out


def in_view(points: np.ndarray, views: Sequence[DepthView], min_depth_m: float, max_depth_m: float) -> np.ndarray:
    """(N,) int: how many views had each point inside their image, between ``min_depth_m`` and ``max_depth_m`` from the
    camera, whatever their depth there (seen, hidden behind a surface, or nothing returned)."""
    out = np.zeros(len(np.asarray(points).reshape(-1, 3)), int)
    for ok, _, _ in _view_depths(points, views, min_depth_m, max_depth_m):
        out += ok
    return out


SeenPastObserver = Callable[[np.ndarray, np.ndarray], None]
# ``observer(points, counts)`` with the points and the result of every ``seen_past`` (a diagnostic measuring what the
# scan filter drops: ``bench.diagnostics.scan_filter``)
_seen_past_observers: Observers[SeenPastObserver] = Observers()
observing_seen_past = _seen_past_observers.observing


def seen_past(points: np.ndarray, views: Sequence[DepthView], min_depth_m: float, max_depth_m: float,
              margin_m: float, observed: bool = True) -> np.ndarray:
    """(N,) int: how many views looked straight past each point: inside the image and the depth range, and the
    view's depth at the pixel lies more than ``margin_m`` beyond it (or there is none). A point many views see
    past is not a surface: a mixed pixel at an organ's edge, depth noise. The observers see the call (the scan
    filter's) unless ``observed`` is off (the scene's own checks of the model and of a cut)."""
    out = np.zeros(len(np.asarray(points).reshape(-1, 3)), int)
    for ok, z, d in _view_depths(points, views, min_depth_m, max_depth_m):
        out += ok & ((d <= 0.0) | (d > z + margin_m))
    if observed and _seen_past_observers:
        _seen_past_observers.notify(np.asarray(points), out)
    return out


class PerceivedScene:
    """The perceived vine by layers (module docstring) and the static world; ``world()`` is the collision world
    of both. ``padding_m``: the spheres' padding per layer (a layer not named: ``planning.collision.vine_padding_m``);
    ``hidden_past_views``: a hidden point that this many of the last scan's views looked straight past is left out
    (0: none is)."""

    def __init__(self, static_world: Callable[[], CollisionWorld], voxel_m: float = 0.006,
                 min_z: float = -np.inf, max_range_m: float = 1.2, min_points: dict[str, int] | None = None,
                 keepout_views: int = 2, padding_m: dict[str, float] | None = None, hidden_past_views: int = 0) -> None:
        self._static = static_world
        self._voxel = voxel_m
        # A voxel is an obstacle when at least this many points of one batch fall in it: real surfaces fill
        # voxels densely, depth noise and flying pixels scatter single points into free space.
        self.min_points = {"detect": 2, "fused": 3, "hidden": 1, **(min_points or {})}
        self.min_z = min_z
        self.max_range_m = max_range_m
        self.padding_m = dict(padding_m or {})
        unknown = sorted(set(self.padding_m) - set(LAYERS))
        if unknown:
            raise ValueError(f"padding_m: expected layers among {list(LAYERS)}, got {unknown}")
        self.hidden_past_views = hidden_past_views
        # The last scan's accepted views and their depth range (``add_fused``): what ``add_hidden`` checks against.
        self._scan_views: tuple[list[DepthView], tuple[float, float]] = ([], (0.07, 0.5))
        # Per layer: the occupied voxels' keys and the centroid of the points that filled each.
        self._layers: dict[str, tuple[np.ndarray, np.ndarray]] = {name: _empty() for name in LAYERS}
        self._world: CollisionWorld | None = None
        self._keepout_centers: np.ndarray | None = None  # the static world's keep-out cells
        self._keepout_views = np.zeros(0, int)  # how many views saw through each
        self.keepout_views = keepout_views

    def _voxels(self, points: np.ndarray, min_points: int = 1) -> tuple[np.ndarray, np.ndarray]:
        pts = np.asarray(points, float).reshape(-1, 3)
        ok = np.all(np.isfinite(pts), axis=1) & (pts[:, 2] >= self.min_z) & (np.linalg.norm(pts, axis=1) <= self.max_range_m)
        pts = pts[ok]
        if not len(pts):
            return _empty()
        keys, inverse, counts = np.unique(np.floor(pts / self._voxel).astype(np.int64), axis=0, return_inverse=True,
                                          return_counts=True)
        inverse = inverse.reshape(-1)
        cents = np.column_stack([np.bincount(inverse, pts[:, k], len(keys)) for k in range(3)]) / counts[:, None]
        keep = counts >= min_points
        return keys[keep], cents[keep]

    @classmethod
    def from_config(cls, static_world: Callable[[], CollisionWorld], planning: PlanningConfig,
                    ground_z: float) -> PerceivedScene:
        """The mission's scene: ``planning.collision``'s voxel and range, ``planning.scan_surface``'s padding of the
        scanned surface (with ``method: points`` the raw cloud's: ``vine_padding_m``) and its check of the hidden
        wood; nothing below 10 cm above the ground."""
        coll, surf = planning.collision, planning.scan_surface
        padding = {"fused": surf.padding_m} if surf.method == "tsdf" else {}
        return cls(static_world, coll.voxel_m, min_z=ground_z + 0.1, max_range_m=coll.local_radius_m,
                   padding_m=padding, hidden_past_views=surf.hidden_past_views)

    def add_points(self, points: np.ndarray, layer: str = "detect") -> int:
        """Add points (N, 3, base_link) to a layer; returns how many new voxels they filled (a voxel filled again
        takes the new points' centroid)."""
        if layer not in self._layers:
            raise ValueError(f"layer: expected one of {sorted(self._layers)}, got {layer!r}")
        keys, cents = self._voxels(points, self.min_points.get(layer, 1))
        old_keys, old_cents = self._layers[layer]
        before = len(old_keys)
        all_keys = np.vstack([keys, old_keys])
        all_cents = np.vstack([cents, old_cents])
        merged, first = np.unique(all_keys, axis=0, return_index=True)  # the first occurrence: the new points'
        self._layers[layer] = (merged, all_cents[first])
        if len(keys):
            self._world = None
        return len(merged) - before

    def add_fused(self, points: np.ndarray, center: np.ndarray, radius_m: float, covers_m: float | None = None,
                  views: Sequence[DepthView] = (), depth_range_m: tuple[float, float] = (0.07, 0.5),
                  seen_margin_m: float = 0.01, seen_views: int = 2) -> int:
        """A region's fused cloud: drop the detect voxels within ``radius_m`` of ``center`` (with ``covers_m``: only
        those within ``covers_m`` of a fused point, or that at least ``seen_views`` (0: none) of the scan's ``views``
        looked through within their ``depth_range_m``, ``seen_through`` with ``seen_margin_m``: what lay outside the scan's
        view or behind what it saw stays), add the cloud. With ``views``, a voxel near a fused point goes only if one
        of them had it in its image (``in_view``, up to ``covers_m`` beyond the depth range): next to where the scan's
        view ended, as at the top of a cane taller than the scan looked, the detect depth is all there is of the
        wood. Returns how many new voxels the cloud filled."""
        keys, cents = self._layers["detect"]
        pts = np.asarray(points, float).reshape(-1, 3)
        self._scan_views = (list(views), depth_range_m)
        if len(keys):
            drop = np.linalg.norm(cents - np.asarray(center, float), axis=1) <= radius_m
            if covers_m is not None and np.any(drop):
                idx = np.flatnonzero(drop)
                near = np.zeros(len(idx), bool)
                if len(pts):
                    d, _ = cKDTree(pts).query(cents[idx], distance_upper_bound=covers_m)
                    near = np.isfinite(d)
                if len(views) and np.any(near):
                    near[near] = in_view(cents[idx[near]], views, depth_range_m[0], depth_range_m[1] + covers_m) > 0
                if len(views) and seen_views > 0:
                    near |= seen_through(cents[idx], views, depth_range_m[0], depth_range_m[1], seen_margin_m) >= seen_views
                drop[idx] = near
            self._layers["detect"] = (keys[~drop], cents[~drop])
        self._world = None
        return self.add_points(pts, "fused")

    def add_hidden(self, points: np.ndarray, margin_m: float = 0.005) -> int:
        """Wood no camera saw (N, 3, base_link: the plant model's backs of what the last scan saw the front of) joins
        the ``hidden`` layer, but the points that ``hidden_past_views`` of the last scan's views looked straight past
        (their depth more than ``margin_m`` beyond: ``seen_past``), where the model's surface lies off the wood in
        space the cameras saw empty. Returns how many new voxels the rest filled."""
        pts = np.asarray(points, float).reshape(-1, 3)
        views, depth_range = self._scan_views
        if self.hidden_past_views > 0 and views and len(pts):
            past = seen_past(pts, views, depth_range[0], depth_range[1], margin_m, observed=False)
            pts = pts[past < self.hidden_past_views]
        return self.add_points(pts, "hidden")

    def clear_cut_part(self, point: np.ndarray, axis: np.ndarray, length_m: float = 0.6, radius_m: float = 0.025) -> int:
        """After a cut, the part above it is gone: drop the voxels within ``radius_m`` of the organ axis from the
        cut point ``length_m`` onwards (along ``axis``); returns how many were dropped."""
        p = np.asarray(point, float)
        a = np.asarray(axis, float) / max(np.linalg.norm(axis), 1e-12)

        def gone(cents: np.ndarray) -> np.ndarray:
            c = cents - p
            along = c @ a
            off = np.linalg.norm(c - along[:, None] * a, axis=1)
            return (along > 0.004) & (along < length_m) & (off < radius_m)

        return self._drop_voxels(gone)

    def _drop_voxels(self, gone: Callable[[np.ndarray], np.ndarray]) -> int:
        """Drop the voxels ``gone`` picks, judged by the centroid that stands for each in the scene (``_merged``: the
        first layer's that fills it), from every layer at once: a voxel two layers fill leaves the scene whole, or
        stays. Judging each layer's copy by its own centroid could drop one copy and keep the other, whose centroid
        and padding would then stand for the voxel: a scanned voxel forgotten after a cut could leave its hidden twin,
        a model sphere padded wider, across the retreat that was checked before the cut. Returns how many voxels were
        dropped."""
        filled = [n for n in LAYERS if len(self._layers[n][0])]
        if not filled:
            return 0
        keys = np.vstack([self._layers[n][0] for n in filled])
        cents = np.vstack([self._layers[n][1] for n in filled])
        _, first, voxel = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        drop = np.asarray(gone(cents[first]), bool)  # np.unique's first occurrence: the first layer's, as _merged
        if not drop.any():
            return 0
        start = 0
        for n in filled:
            k, c = self._layers[n]
            mine = drop[voxel.reshape(-1)[start:start + len(k)]]
            self._layers[n] = (k[~mine], c[~mine])
            start += len(k)
        self._world = None
        return int(drop.sum())

    def clear_near(self, points: np.ndarray, radius_m: float = 0.006, keeps: np.ndarray | None = None,
                   views: Sequence[DepthView] = (), depth_range_m: tuple[float, float] = (0.07, 0.5),
                   past_margin_m: float = 0.005) -> int:
        """After a cut, what it removed is gone: drop the voxels (every layer) within ``radius_m`` of these points
        (the plant model's surface of the removed wood), but those nearer to ``keeps`` (the model's surface of what
        the cut leaves standing) and, with ``views`` (depth taken after the cut), those that no view looked past
        (``seen_past`` within ``depth_range_m``, by ``past_margin_m``: what still stands, or what no view saw). Returns
        how many were dropped."""
        pts = np.asarray(points, float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if not len(pts):
            return 0
        if not np.isfinite(radius_m) or radius_m <= 0.0:
            raise ValueError(f"radius_m: expected a positive distance, got {radius_m!r}")
        tree = cKDTree(pts)
        kept = None if keeps is None or not len(keeps) else cKDTree(np.asarray(keeps, float).reshape(-1, 3))

        def gone(cents: np.ndarray) -> np.ndarray:
            d, _ = tree.query(cents, distance_upper_bound=radius_m)
            out = np.isfinite(d)
            if kept is not None and np.any(out):
                dk, _ = kept.query(cents[out])
                out[np.flatnonzero(out)[dk < d[out]]] = False
            if len(views) and np.any(out):
                idx = np.flatnonzero(out)
                past = seen_past(cents[idx], views, depth_range_m[0], depth_range_m[1], past_margin_m, observed=False)
                out[idx[past == 0]] = False
            return out

        return self._drop_voxels(gone)

    def forget_cut(self, point: np.ndarray, axis: np.ndarray, removes: np.ndarray | None = None,
                   keeps: np.ndarray | None = None, stump_radius_m: float = 0.03,
                   views: Sequence[DepthView] = (), depth_range_m: tuple[float, float] = (0.07, 0.5)) -> int:
        """After a cut closed at ``point`` on an organ along ``axis``: drop the plant model's surface of what it
        removed (``removes``; ``clear_near``, but what lies nearer to ``keeps``, the model's surface of what it leaves
        standing: a cane growing alongside the removed part, or from below the cut, is not forgotten with it where the
        two lie a few millimetres apart; with ``views``, depth taken after the cut, only where one of them looked past
        it), but not the stump: points of ``removes`` within ``stump_radius_m`` of the axis and below 4 mm above
        ``point`` stay (the rules placed the cut lower than where a slid pose closed the blades). Without a model, the
        part above it (``clear_cut_part``: a straight cylinder along the axis, which also takes the kept wood beside
        the organ). Returns how many voxels were dropped."""
        p = np.asarray(point, float)
        a = np.asarray(axis, float) / max(float(np.linalg.norm(axis)), 1e-12)
        if removes is None or not len(removes):
            return self.clear_cut_part(p, a)
        rel = np.asarray(removes, float).reshape(-1, 3) - p
        along = rel @ a
        off = np.linalg.norm(rel - along[:, None] * a, axis=1)
        stump = (along < 0.004) & (off < stump_radius_m)
        return self.clear_near(np.asarray(removes, float).reshape(-1, 3)[~stump], keeps=keeps, views=views,
                               depth_range_m=depth_range_m)

    def _keepout(self) -> np.ndarray:
        if self._keepout_centers is None:
            self._keepout_centers = self._static().keepout_centers
            self._keepout_views = np.zeros(len(self._keepout_centers), int)
        return self._keepout_centers

    @property
    def _keepout_seen(self) -> np.ndarray:
        return self._keepout_views >= self.keepout_views

    def see(self, views: Sequence[DepthView], depth_range_m: tuple[float, float] = (0.07, 0.5), margin_m: float = 0.0) -> int:
        """Count the views that saw through each keep-out cell's centre (``seen_through``: within ``depth_range_m``, the
        view's surface at most ``margin_m`` before the centre, or no return); a cell ``keepout_views`` views saw
        through leaves the world: cameras saw that space empty, or the surface in it, which the points model (two, so
        that one view's dropped pixels do not open a trunk). Returns how many cells left."""
        centers = self._keepout()
        todo = np.flatnonzero(~self._keepout_seen)
        if not len(todo) or not len(views):
            return 0
        self._keepout_views[todo] += seen_through(centers[todo], views, depth_range_m[0], depth_range_m[1], margin_m)
        left = int(self._keepout_seen[todo].sum())
        if left:
            self._world = None
        return left

    @property
    def keepout_left(self) -> int:
        """How many cells of the static world's keep-out the cameras have not seen through yet."""
        return int(len(self._keepout()) - self._keepout_seen.sum())

    def layer_points(self, layer: str) -> np.ndarray:
        """The occupied voxels' centroids of one layer (``LAYERS``)."""
        if layer not in self._layers:
            raise ValueError(f"layer: expected one of {sorted(self._layers)}, got {layer!r}")
        return self._layers[layer][1].copy()

    def _merged(self) -> tuple[np.ndarray, np.ndarray]:
        """One point per occupied voxel (the centroid of the first of ``LAYERS`` that filled it) and its layer's index."""
        keys = np.vstack([self._layers[n][0] for n in LAYERS])
        cents = np.vstack([self._layers[n][1] for n in LAYERS])
        layer = np.concatenate([np.full(len(self._layers[n][0]), i) for i, n in enumerate(LAYERS)])
        if not len(keys):
            return np.zeros((0, 3)), np.zeros(0, int)
        _, first = np.unique(keys, axis=0, return_index=True)
        first = np.sort(first)
        return cents[first], layer[first]

    @property
    def points(self) -> np.ndarray:
        """One point per occupied voxel: the centroid of the points that filled it (where layers overlap, the first
        of ``LAYERS``: what a scan measured before what the model says is behind it)."""
        return self._merged()[0]

    def world(self) -> CollisionWorld:
        if self._world is None:
            w = self._static()
            if self._keepout_seen.any() and len(w.keepout_centers) == len(self._keepout_seen):
                w.clear_keepout(self._keepout_seen)
            points, layer = self._merged()
            pads = np.array([self.padding_m.get(n, w.cfg.vine_padding_m) for n in LAYERS])
            w.set_vine_points(points, pads[layer] if len(layer) else None)
            self._world = w
        return self._world
