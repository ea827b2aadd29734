"""Merging registered views by point selection (thesis 5.1.4): one point per voxel, the most confident one.

Where several views (or several pixels of one view) see the same voxel, the point with the highest segmenter
score is kept with all its attributes; ties keep the point of the earlier view. Unlike a voxel
down-sampling that averages (Open3D's ``voxel_down_sample``), selection never blends two classes or two
instances into one point, and keeps each point's provenance (view, pixel).
"""

from __future__ import annotations

import numpy as np

_KEY_LIMIT = 2.0**53


def voxel_keys(positions: np.ndarray, voxel_size: float) -> np.ndarray:
    """One int64 key per point, equal for points in the same voxel of edge ``voxel_size`` (m).

    Keys are only comparable within one call (they are relative to the cloud's minimum corner).
    """
    if len(positions) == 0:
        return np.zeros(0, np.int64)
    pos = np.asarray(positions)
    if pos.dtype != np.float32 and pos.dtype != np.float64:
        pos = pos.astype(np.float64)
    cells = np.floor(np.ascontiguousarray(pos.T) * pos.dtype.type(1.0 / voxel_size))  # (3, N), coordinate-major
    lo = cells.min(axis=1)
    span = (cells.max(axis=1) - lo + 1).astype(np.float64)
    if float(np.prod(span)) < _KEY_LIMIT and float(span.max()) < 2**24:
        key = (cells[0] - lo[0]).astype(np.float64)  # exact: every step stays below 2**53
        key *= span[1]
        key += cells[1] - lo[1]
        key *= span[2]
        key += cells[2] - lo[2]
        return key.astype(np.int64)
    # A cloud too large for packed keys: number the occupied voxels instead (slower, same grouping).
    _, inverse = np.unique((cells.T - lo).astype(np.int64), axis=0, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64)


def select_by_score(positions: np.ndarray, score: np.ndarray, voxel_size: float,
                    tiebreak: np.ndarray | None = None) -> np.ndarray:
    """Indices of the kept points (sorted), one per occupied voxel: the highest score wins.

    Equal scores (to 1e-5) are decided by the lower ``tiebreak`` value (e.g. the view index: the earlier view
    wins); among points equal on both, the choice is arbitrary but deterministic.
    """
    n = len(positions)
    if n == 0:
        return np.zeros(0, np.int64)
    score = np.asarray(score)
    if score.shape != (n,) or not np.all(np.isfinite(score)):
        raise ValueError(f"select_by_score: expected {n} finite scores, got shape {score.shape}")
    tb = np.zeros(n, np.int64) if tiebreak is None else np.asarray(tiebreak, np.int64)
    keys = voxel_keys(positions, voxel_size)
    q = np.clip(np.rint((1.0 - np.clip(score.astype(np.float64), 0.0, 1.0)) * 65535.0), 0, 65535).astype(np.int64)
    if keys.max() < (1 << 38) and tb.min() >= 0 and tb.max() < 256:
        # Packed sort key (voxel, 1 - score, tiebreak): one integer sort instead of a three-key lexsort.
        packed = (keys << 24) | (q << 8) | tb
        order = np.argsort(packed)
    else:
        order = np.lexsort((np.arange(n), tb, q, keys))
    ks = keys[order]
    first = np.ones(n, bool)
    first[1:] = ks[1:] != ks[:-1]
    return np.sort(order[first])
