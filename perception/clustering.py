"""Instances across views (thesis 5.3, inference-based clustering) and the density fallback (5.1.5).

A segmenter numbers its instances anew in every frame, so instances are associated geometrically: each
per-view instance is the set of cells it occupies on a coarse occupancy grid (``association_voxels``, coarser
than the merge voxel so that depth noise does not decide overlap). Views are visited in scan order; a view's
instance joins the global instance *of the same class* with which it has the highest 3D IoU, provided the IoU
reaches ``iou_threshold`` or one of the two lies mostly inside the other (``containment_threshold``: a partial
view of a cane inside the fused cane). Otherwise it starts a new global instance. When it also covers most of
another global instance of its class, the two globals were one organ seen in pieces and are merged.

Two instances of one view are never put into one global instance (nor are two globals merged when both hold
an instance of the same view): where the segmenter told two organs apart, they stay apart. This is what keeps
the nodes at the base of two canes of one spur (often less than 1 cm apart, closer than the association grid)
from merging into one. Because association needs overlap of volumes and not mere proximity, canes of different
regions that touch or cross stay apart as well.

Points without instance evidence (masks without identity, or per-view instances too small to associate) are
clustered per class by Open3D's DBSCAN; a cluster touching a global instance of its class joins it, a large
enough isolated cluster becomes an instance, the rest stays unassigned (instance -1). HDBSCAN, which the thesis
moved to, is not available in the project's dependencies (it lives in scikit-learn); with instance evidence
doing the separation, DBSCAN only handles leftovers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from perception.backprojection import make_cloud
from perception.config import FusionConfig
from perception.merging import voxel_keys

UNASSIGNED = -1


@dataclass
class Association:
    """Result of associating per-view instances: ``global_of[(view, view_instance)]`` is a global id."""

    global_of: dict[tuple[int, int], int]
    members: dict[int, list[tuple[int, int]]] = field(default_factory=dict)  # global id -> its view instances
    class_of: dict[int, int] = field(default_factory=dict)  # global id -> class id
    merges: int = 0  # globals merged because one view instance covered both

    def lookup(self, view: np.ndarray, instance: np.ndarray) -> np.ndarray:
        """Global id of each point given its view and per-view instance (UNASSIGNED when none)."""
        out = np.full(len(view), UNASSIGNED, np.int64)
        if not self.global_of or len(view) == 0:
            return out
        keys = np.array(list(self.global_of), np.int64)
        vals = np.array(list(self.global_of.values()), np.int64)
        width = int(max(keys[:, 1].max(), int(instance.max(initial=0)))) + 2
        code = keys[:, 0] * width + keys[:, 1]
        order = np.argsort(code)
        code, vals = code[order], vals[order]
        q = view.astype(np.int64) * width + instance.astype(np.int64)
        pos = np.clip(np.searchsorted(code, q), 0, len(code) - 1)
        hit = (code[pos] == q) & (instance >= 0)
        out[hit] = vals[pos[hit]]
        return out


class _UnionFind:
    def __init__(self) -> None:
        self.parent: list[int] = []

    def add(self) -> int:
        self.parent.append(len(self.parent))
        return len(self.parent) - 1

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, keep: int, other: int) -> None:
        a, b = self.find(keep), self.find(other)
        if a != b:
            self.parent[b] = a


def associate_instances(positions: np.ndarray, class_id: np.ndarray, view: np.ndarray, instance: np.ndarray,
                        view_order: list[int], cfg: FusionConfig) -> Association:
    """Associate per-view instances into global instances by 3D IoU (see the module docstring).

    Inputs are the registered points of all views before merging (positions in base_link, per-point class,
    view and per-view instance index). Instances with fewer than ``min_instance_points`` points are left out.
    """
    c = cfg.clustering
    assoc = Association({})
    has = instance >= 0
    if not np.any(has):
        return assoc
    vw, ins = view[has].astype(np.int64), instance[has].astype(np.int64)
    width = int(ins.max()) + 1
    uid_all = vw * width + ins  # one id per (view, per-view instance)
    counts = np.bincount(uid_all)
    n_uid = len(counts)
    big = counts >= c.min_instance_points
    keep = big[uid_all]
    if not np.any(keep):
        return assoc
    uid_class = np.zeros(n_uid, np.int64)
    uid_class[uid_all] = class_id[has]
    uid_all = uid_all[keep]
    cell = voxel_keys(positions[has][keep], cfg.m(c.association_voxels))
    # The occupied (cell, instance) pairs: one sort of the points, then everything works on the pairs.
    if int(cell.max()) < (1 << 62) // max(n_uid, 1):
        code = np.unique(cell * n_uid + uid_all)
        pair_cell_raw, pair_uid = code // n_uid, code % n_uid
    else:
        stacked = np.unique(np.column_stack([cell, uid_all]), axis=0)
        pair_cell_raw, pair_uid = stacked[:, 0], stacked[:, 1]
    _, pair_cell = np.unique(pair_cell_raw, return_inverse=True)
    pair_cell = pair_cell.reshape(-1)
    n_cells = int(pair_cell.max()) + 1
    order = np.argsort(pair_uid, kind="stable")
    pair_uid, pair_cell = pair_uid[order], pair_cell[order]
    uid_view = np.arange(n_uid) // width
    uid_inst = np.arange(n_uid) % width

    uf = _UnionFind()
    g_pairs_g: list[np.ndarray] = []
    g_pairs_c: list[np.ndarray] = []
    g_class: list[int] = []
    g_views: list[set[int]] = []  # views whose instances a global holds (indexed by union-find root)
    starts = np.searchsorted(pair_uid, np.arange(n_uid + 1))
    for v in view_order:
        locs = [int(u) for u in np.flatnonzero((uid_view == v) & big)]
        if not locs:
            continue
        n_glob = len(g_class)
        cand_iou = np.zeros((len(locs), 0))
        bridge = np.zeros((len(locs), 0), bool)
        if n_glob:
            roots = np.array([uf.find(g) for g in range(n_glob)], np.int64)
            gg = roots[np.concatenate(g_pairs_g)]
            gcell = np.concatenate(g_pairs_c)
            gp = np.unique(gg * n_cells + gcell)
            G = sparse.csr_matrix((np.ones(len(gp)), (gp // n_cells, gp % n_cells)), shape=(n_glob, n_cells))
            g_size = np.asarray(G.sum(axis=1)).reshape(-1)
            rows = np.concatenate([np.full(starts[u + 1] - starts[u], k) for k, u in enumerate(locs)])
            colsl = np.concatenate([pair_cell[starts[u]:starts[u + 1]] for u in locs])
            L = sparse.csr_matrix((np.ones(len(rows)), (rows, colsl)), shape=(len(locs), n_cells))
            l_size = np.asarray(L.sum(axis=1)).reshape(-1)
            inter = (L @ G.T).toarray()
            union = l_size[:, None] + g_size[None, :] - inter
            with np.errstate(divide="ignore", invalid="ignore"):
                iou = np.where(union > 0, inter / union, 0.0)
                cont_l = np.where(l_size[:, None] > 0, inter / l_size[:, None], 0.0)
                cont_g = np.where(g_size[None, :] > 0, inter / np.maximum(g_size[None, :], 1), 0.0)
            # The same class, and a global not merged into another one (its own root).
            same = (uid_class[locs][:, None] == np.asarray(g_class)[None, :]) & (roots == np.arange(n_glob))[None, :]
            candidate = same & ((iou >= c.iou_threshold) | (np.maximum(cont_l, cont_g) >= c.containment_threshold))
            cand_iou = np.where(candidate, iou, -1.0)
            bridge = same & ((iou >= c.iou_threshold) | (cont_g >= c.containment_threshold))
        # Best matches first; a global holds at most one instance of a view (the segmenter told them apart there).
        best_first = sorted(range(len(locs)), key=lambda k: -float(cand_iou[k].max(initial=-1.0)))
        for k in best_first:
            u = locs[k]
            key = (int(uid_view[u]), int(uid_inst[u]))
            g = -1
            for cand in np.argsort(-cand_iou[k], kind="stable"):
                if cand_iou[k, cand] < 0:
                    break
                if v not in g_views[uf.find(int(cand))]:
                    g = uf.find(int(cand))
                    break
            if g < 0:
                g = uf.add()
                g_class.append(int(uid_class[u]))
                g_views.append(set())
            else:
                for g2 in np.flatnonzero(bridge[k]):
                    r2, r = uf.find(int(g2)), uf.find(g)
                    if r2 != r and not (g_views[r2] & g_views[r]) and v not in g_views[r2]:
                        uf.union(r, r2)
                        g_views[r] |= g_views[r2]
                        assoc.merges += 1
                g = uf.find(g)
            g_views[g].add(v)
            assoc.global_of[key] = g
            g_pairs_g.append(np.full(starts[u + 1] - starts[u], g, np.int64))
            g_pairs_c.append(pair_cell[starts[u]:starts[u + 1]])
    # Resolve merges and number the globals densely in order of creation.
    dense_ids: dict[int, int] = {}
    for key, g in assoc.global_of.items():
        r = uf.find(g)
        gid = dense_ids.setdefault(r, len(dense_ids))
        assoc.global_of[key] = gid
        assoc.members.setdefault(gid, []).append(key)
        assoc.class_of[gid] = g_class[r]
    return assoc


def cluster_unassigned(positions: np.ndarray, class_id: np.ndarray, instance: np.ndarray, next_id: int,
                       cfg: FusionConfig) -> tuple[np.ndarray, int, int]:
    """Give instances to points with ``instance == UNASSIGNED`` by per-class DBSCAN (see the module docstring).

    Other negative values mark points that are neither clustered nor used as instances (left as they are).
    Returns the updated instance array, how many new instances were made, and how many points stay unassigned.
    """
    c = cfg.clustering
    out = instance.copy()
    eps = cfg.m(c.dbscan_eps_voxels)
    made = 0
    for cid in np.unique(class_id[instance == UNASSIGNED]):
        todo = np.flatnonzero((instance == UNASSIGNED) & (class_id == cid))
        owned = np.flatnonzero((instance >= 0) & (class_id == cid))
        labels = np.asarray(make_cloud(positions[todo]).cluster_dbscan(eps, c.dbscan_min_points).numpy(), np.int64)
        tree = cKDTree(positions[owned]) if len(owned) else None
        near = np.full(len(todo), UNASSIGNED, np.int64)
        if tree is not None:
            d, j = tree.query(positions[todo], k=1, distance_upper_bound=eps)
            hit = np.isfinite(d)
            near[hit] = instance[owned[j[hit]]]
        for lab in np.unique(labels[labels >= 0]):
            members = labels == lab
            touched = near[members]
            touched = touched[touched != UNASSIGNED]
            if touched.size:
                out[todo[members]] = np.bincount(touched).argmax()
            elif members.sum() >= c.min_cluster_points:
                out[todo[members]] = next_id + made
                made += 1
    return out, made, int(np.count_nonzero(out == UNASSIGNED))
