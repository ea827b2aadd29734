"""A D405-like depth-noise model: range-squared error, missing depth on thin or grazing surfaces, flying pixels."""

from __future__ import annotations

import numpy as np

from sim_hw.config import DepthNoiseConfig


def apply_depth_noise(depth_m: np.ndarray, cos_incidence: np.ndarray, radius_m: np.ndarray, fx: float,
                      cfg: DepthNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """Return a noisy copy of ``depth_m`` (0 = no depth). Deterministic for a given rng state.

    - Gaussian error with std ``k z^2``, where ``k = sigma_at_half_m / 0.25`` (2 % at 0.5 m by default);
    - depth lost with probability ``grazing_drop_p`` where the view is grazing (|cos| < ``grazing_cos``);
    - depth lost with probability ``thin_drop_p`` on organs whose projected diameter is below ``thin_px``;
    - at depth edges (a step above ``edge_jump_m`` to a neighbour), flying pixels with probability
      ``flying_p``, placed at a random depth between the two sides.
    """
    if not cfg.enabled:
        return depth_m.copy()
    d = depth_m.astype(np.float32).copy()
    valid = d > 0
    k = cfg.sigma_at_half_m / 0.25
    d = np.where(valid, d + rng.normal(0.0, 1.0, d.shape).astype(np.float32) * (k * d * d), 0.0)
    u = rng.uniform(size=d.shape)
    drop = valid & (cos_incidence < cfg.grazing_cos) & (u < cfg.grazing_drop_p)
    with np.errstate(divide="ignore", invalid="ignore"):
        diam_px = np.where(valid, 2.0 * radius_m * fx / np.maximum(depth_m, 1e-6), np.inf)
    u2 = rng.uniform(size=d.shape)
    drop |= valid & (radius_m > 0) & (diam_px < cfg.thin_px) & (u2 < cfg.thin_drop_p)
    # Flying pixels at depth discontinuities (compare with the right and lower neighbours).
    src = depth_m
    edge = np.zeros_like(valid)
    other = np.zeros_like(d)
    for axis in (0, 1):
        nb = np.roll(src, -1, axis=axis)
        jump = (np.abs(nb - src) > cfg.edge_jump_m) & (src > 0) & (nb > 0)
        if axis == 0:
            jump[-1, :] = False
        else:
            jump[:, -1] = False
        other = np.where(jump & ~edge, nb, other)
        edge |= jump
    fly = edge & (rng.uniform(size=d.shape) < cfg.flying_p)
    mix = rng.uniform(size=d.shape).astype(np.float32)
    d = np.where(fly, mix * src + (1.0 - mix) * other, d)
    d[drop] = 0.0
    d[d < 0] = 0.0
    return d.astype(np.float32)
