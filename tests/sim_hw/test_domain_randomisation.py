"""Renders a segmentation network can learn shape from (issue 35): bark colours that never name a class, and the
randomisation of a frame that leaves its labels alone."""

from __future__ import annotations

import numpy as np

from perception.types import CLASS_IDS, CameraIntrinsics
from sim_hw.config import SimConfig
from sim_hw.domain_randomisation import randomise_frame
from sim_hw.meshes import build_scene_mesh
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.sim import truth_params
from sim_hw.views import sample_robot_view


def test_no_bark_colour_names_an_organ_class() -> None:
    """Over a few vines, every class's albedo range overlaps every other's: brightness alone tells none apart."""
    sim = SimConfig()
    per_class: dict[int, list[float]] = {}
    for seed in range(4):
        mesh = build_scene_mesh(generate_vine(sim.procedural, seed))
        vine_tris = mesh.klass > 0
        for cls, albedo in zip(mesh.klass[vine_tris], mesh.albedo[vine_tris].mean(axis=1), strict=True):
            per_class.setdefault(int(cls), []).append(float(albedo))
    ranges = {c: (min(v), max(v)) for c, v in per_class.items()}
    assert set(ranges) == set(CLASS_IDS.values())
    for a, (lo_a, hi_a) in ranges.items():
        for b, (lo_b, hi_b) in ranges.items():
            assert lo_a < hi_b and lo_b < hi_a, (a, b, ranges)


def test_a_randomised_frame_keeps_the_organs_where_they_are_and_changes_the_rest() -> None:
    sim = SimConfig()
    vine = generate_vine(sim.procedural, 5)
    K = CameraIntrinsics.from_hfov(212, 120, 87.0)
    rng = np.random.default_rng(0)
    res = VineRenderer(vine).render(sample_robot_view(vine, vine.region_truth(truth_params(sim)), rng), K, rng)
    sky = res.cos_incidence == 0.0
    assert sky.any() and (res.instance_ids > 0).any()
    a = randomise_frame(res.rgb, res.depth_m, sky, np.random.default_rng(7))
    b = randomise_frame(res.rgb, res.depth_m, sky, np.random.default_rng(7))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])  # seeded
    rgb, depth = a
    assert rgb.shape == res.rgb.shape and rgb.dtype == np.uint8
    assert np.abs(rgb[sky].astype(int) - res.rgb[sky].astype(int)).mean() > 5.0  # another background
    organs = res.instance_ids > 0  # repainted only by the global changes: the wood stays where it was, as it was
    assert np.corrcoef(rgb[organs].mean(axis=1), res.rgb[organs].mean(axis=1))[0, 1] > 0.8
    holes = (depth == 0.0) & (res.depth_m > 0.0)
    assert 0.001 < holes.mean() < 0.1
    assert np.array_equal(depth[~holes], res.depth_m[~holes])  # depth otherwise untouched
