"""Domain randomisation of rendered frames for training a segmentation network that must later see photos.

A network trained on clean renders learns the renderer: one sky, one exposure, no blur, nothing behind the row.
``randomise_frame`` varies what a photo of a dormant vine varies and the labels do not depend on: what lies behind
the vine (sky, the next row's wood, soil, leaves on the ground), exposure and white balance, blur and sensor noise,
and holes in the depth image. The masks are untouched: everything painted goes behind the labelled wood or over
pixels that no organ covers, and blur and noise move no outline by more than a pixel.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter, zoom

BACKGROUNDS = ("sky", "next_row", "soil", "leaves")


def _noise_texture(h: int, w: int, rng: np.random.Generator, cell_px: float) -> np.ndarray:
    """Smooth value noise in [0, 1] of shape (h, w) with features about ``cell_px`` wide."""
    gh, gw = max(2, int(h / cell_px) + 2), max(2, int(w / cell_px) + 2)
    coarse = rng.uniform(0.0, 1.0, (gh, gw))
    fine = zoom(coarse, (h / gh + 1e-3, w / gw + 1e-3), order=3)[:h, :w]
    lo, hi = float(fine.min()), float(fine.max())
    return (fine - lo) / max(hi - lo, 1e-6)


def _background(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """An (h, w, 3) float image of what may lie behind a vine row, drawn from ``BACKGROUNDS``."""
    kind = BACKGROUNDS[int(rng.integers(len(BACKGROUNDS)))]
    if kind == "sky":
        top, bottom = rng.uniform(0.55, 0.95, 3), rng.uniform(0.45, 0.9, 3)
        ramp = np.linspace(0.0, 1.0, h)[:, None, None]
        img = top * (1.0 - ramp) + bottom * ramp + 0.05 * _noise_texture(h, w, rng, 120.0)[..., None]
        return np.broadcast_to(img, (h, w, 3)).copy()
    if kind == "next_row":  # out-of-focus wood and posts of the next row: bark tones, vertical and slanted strokes
        tone = rng.uniform(0.3, 0.6) * np.array([1.0, 0.88, 0.75]) * rng.uniform(0.9, 1.1, 3)
        img = np.clip(tone * (0.7 + 0.6 * _noise_texture(h, w, rng, 60.0))[..., None], 0.0, 1.0)
        for _ in range(int(rng.integers(4, 16))):
            x0, x1 = rng.uniform(0, w, 2)
            width = rng.uniform(2.0, 14.0)
            colour = rng.uniform(0.2, 0.55) * np.array([1.0, 0.85, 0.7]) * rng.uniform(0.85, 1.15, 3)
            ys = np.arange(h)[:, None]
            xs = np.arange(w)[None, :]
            centre = x0 + (x1 - x0) * ys / max(h - 1, 1)
            stroke = np.abs(xs - centre) < width / 2.0
            img[stroke] = colour
        return gaussian_filter(img, sigma=(rng.uniform(1.0, 3.0), rng.uniform(1.0, 3.0), 0.0))
    if kind == "soil":
        tone = rng.uniform(0.25, 0.55) * np.array([1.0, 0.85, 0.68]) * rng.uniform(0.9, 1.1, 3)
        return np.clip(tone * (0.75 + 0.5 * _noise_texture(h, w, rng, 8.0))[..., None], 0.0, 1.0)
    # leaves on the ground: dry leaves, yellow to brown blotches on soil
    img = np.clip(rng.uniform(0.25, 0.45) * (0.8 + 0.4 * _noise_texture(h, w, rng, 10.0))[..., None]
                  * np.array([1.0, 0.85, 0.7]), 0.0, 1.0)
    blotch = _noise_texture(h, w, rng, 25.0) > rng.uniform(0.55, 0.75)
    img[blotch] = np.clip(rng.uniform(0.45, 0.8, 3) * np.array([1.0, 0.8, 0.35]), 0.0, 1.0)
    return img


def randomise_frame(rgb: np.ndarray, depth_m: np.ndarray, background: np.ndarray, rng: np.random.Generator,
                    hole_fraction: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """(rgb, depth) of one rendered frame after randomisation; the boolean ``background`` says which pixels' rays
    met no surface (the rendered sky).

    The sky is replaced by a drawn background; then exposure (a gain and a gamma), white balance (a gain per
    channel), blur (a Gaussian of up to 1.2 px, half the frames) and sensor noise (Gaussian, 0.4-3 % of full scale)
    are applied to the whole image, and about ``hole_fraction`` of the depth pixels, in blobs, are set to no depth."""
    h, w = depth_m.shape
    img = rgb.astype(np.float32) / 255.0
    if background.any():
        img[background] = _background(h, w, rng)[background]
    img = np.clip(img * rng.uniform(0.6, 1.4), 0.0, 1.0) ** rng.uniform(0.8, 1.25)
    img = img * rng.uniform(0.9, 1.1, 3)
    if rng.uniform() < 0.5:
        sigma = rng.uniform(0.3, 1.2)
        img = gaussian_filter(img, sigma=(sigma, sigma, 0.0))
    img = img + rng.normal(0.0, rng.uniform(0.004, 0.03), img.shape)
    out_rgb = (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    depth = depth_m.copy()
    if hole_fraction > 0.0:  # blobs over twice the fraction, each pixel of them lost at even odds
        texture = _noise_texture(h, w, rng, 12.0)
        holes = texture >= np.quantile(texture, 1.0 - min(2.0 * hole_fraction, 1.0))
        holes &= rng.uniform(0.0, 1.0, (h, w)) < 0.5
        depth[holes] = 0.0
    return out_rgb, depth
