"""Random streams keyed on what a frame shows (the camera's pose), not on how many frames came before it.

The simulated camera's depth noise and the oracle segmenter's errors are drawn per frame. Drawn from one
sequence over a mission, any change that adds or drops a frame (a follow-up scan, a rescan, a dropped frame)
would redraw the noise of every later frame, and two runs of the mission benchmark would compare different
noise in the regions the change never touched. Keyed on the camera pose, rounded (``POSITION_STEP_M``,
``ROTATION_STEP``), a view gets the same noise whatever came before it; a view taken again at the same pose
gets the next stream of that pose (``PoseStreams`` counts them), so repeated views stay independent.
"""

from __future__ import annotations

import hashlib

import numpy as np

POSITION_STEP_M = 0.001  # camera positions this close round to the same key (m)
ROTATION_STEP = 0.001  # rotation-matrix entries this close round to the same key


def pose_key(T: np.ndarray) -> tuple[int, ...]:
    """The rounded pose: four 32-bit words of a hash of the position (``POSITION_STEP_M``) and the rotation's
    entries (``ROTATION_STEP``)."""
    T = np.asarray(T, float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"pose_key: expected a finite 4x4 transform, got shape {T.shape}")
    q = np.concatenate([np.round(T[:3, 3] / POSITION_STEP_M), np.round(T[:3, :3].reshape(-1) / ROTATION_STEP)])
    digest = hashlib.blake2b(q.astype(np.int64).tobytes(), digest_size=16).digest()
    return tuple(int(w) for w in np.frombuffer(digest, dtype="<u4"))


class PoseStreams:
    """One random stream per view: ``next(T)`` gives the stream of ``[seed, salt, pose_key(T), n]`` where n counts
    the earlier views at that rounded pose (since the last ``reset``)."""

    def __init__(self, seed: int, salt: int) -> None:
        if seed < 0 or salt < 0:
            raise ValueError(f"PoseStreams: seed and salt must be >= 0, got seed={seed}, salt={salt}")
        self.seed = int(seed)
        self.salt = int(salt)
        self._seen: dict[tuple[int, ...], int] = {}

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            if seed < 0:
                raise ValueError(f"PoseStreams: seed must be >= 0, got {seed}")
            self.seed = int(seed)
        self._seen.clear()

    def next(self, T: np.ndarray) -> np.random.Generator:
        key = pose_key(T)
        n = self._seen.get(key, 0)
        self._seen[key] = n + 1
        return np.random.default_rng([self.seed, self.salt, *key, n])
