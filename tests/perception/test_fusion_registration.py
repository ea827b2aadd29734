from __future__ import annotations

import numpy as np
import pytest

from perception.config import FusionConfig
from perception.registration import register_views, registration_cloud, rigid_fit
from tests.fusion_helpers import apply, perturbation, rotation, vine_like

N_VIEWS = 8


def _scan(seed: int, mm: float = 5.0, deg: float = 1.0, n_views: int = N_VIEWS):
    """Views of one vine-like object: 85 % of its points each, 0.5 mm noise, an arm pose error each."""
    rng = np.random.default_rng(seed)
    X = vine_like(rng)
    pivot = X.mean(axis=0)
    errors, measured = [], []
    for _ in range(n_views):
        E = perturbation(rng, mm, deg, pivot)
        sub = X[rng.uniform(size=len(X)) < 0.85]
        measured.append(apply(E, sub + rng.normal(0, 0.0005, sub.shape)))
        errors.append(E)
    return X, errors, measured


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.mark.parametrize("strategy", ["chain_loop", "pairwise"])
def test_registration_corrects_injected_pose_errors(strategy: str) -> None:
    cfg = FusionConfig()
    cfg.registration.strategy = strategy
    X, errors, measured = _scan(0)
    clouds = [registration_cloud(k, m, cfg) for k, m in enumerate(measured)]
    rep = register_views(clouds, cfg)
    assert rep.accepted == list(range(N_VIEWS)) and rep.root == 0
    assert rep.icp_calls == (N_VIEWS if strategy == "chain_loop" else N_VIEWS * (N_VIEWS - 1) // 2)
    assert rep.loop_closed
    before = [_rms(apply(E, X), X) for E in errors]
    after = [_rms(apply(rep.correction(k) @ E, X), X) for k, E in enumerate(errors)]
    # Relative to each other the views agree to well under a voxel ...
    G = rigid_fit(np.vstack([apply(rep.correction(k) @ E, X) for k, E in enumerate(errors)]), np.vstack([X] * N_VIEWS))
    relative = [_rms(apply(G @ rep.correction(k) @ E, X), X) for k, E in enumerate(errors)]
    assert max(relative) < 0.4 * cfg.voxel_size_m
    # ... and the anchored cloud keeps only the mean of the arm's errors (about 1/sqrt(n) of one view's).
    assert np.mean(after) < 0.5 * np.mean(before)
    assert all(v.fitness is None or v.fitness > 0.9 for v in rep.views)
    js = rep.to_json()
    assert js["accepted"] == rep.accepted and len(js["views"]) == N_VIEWS


def test_root_anchor_keeps_the_first_view_where_the_arm_put_it() -> None:
    cfg = FusionConfig()
    cfg.registration.anchor = "root"
    X, errors, measured = _scan(1)
    rep = register_views([registration_cloud(k, m, cfg) for k, m in enumerate(measured)], cfg)
    assert np.allclose(rep.correction(0), np.eye(4))
    # Every view lands where the root's (wrong) pose puts the object.
    for k, E in enumerate(errors):
        assert _rms(apply(rep.correction(k) @ E, X), apply(errors[0], X)) < 0.4 * cfg.voxel_size_m


def test_a_view_that_does_not_overlap_is_rejected_and_the_chain_goes_on() -> None:
    cfg = FusionConfig()
    X, errors, measured = _scan(2)
    measured[3] = measured[3] + np.array([0.0, 0.0, 0.4])  # 40 cm off: nothing in common with view 2
    rep = register_views([registration_cloud(k, m, cfg) for k, m in enumerate(measured)], cfg)
    assert rep.views[3].reason == "fitness" and not rep.views[3].accepted and rep.views[3].fitness < 0.5
    assert rep.views[4].accepted and rep.views[4].target == 2
    assert rep.accepted == [0, 1, 2, 4, 5, 6, 7]


def test_views_the_optimisation_moves_too_far_are_dropped() -> None:
    cfg = FusionConfig()
    _, _, measured = _scan(3, mm=0.0, deg=0.0)
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.012]  # 12 mm: ICP recovers it, but 12 mm is more than 2 voxels of correction
    measured[5] = apply(T, measured[5])
    cfg.registration.max_correction_voxels = 2.0
    rep = register_views([registration_cloud(k, m, cfg) for k, m in enumerate(measured)], cfg)
    assert rep.views[5].reason == "moved" and rep.views[5].moved_m > 0.01
    assert rep.accepted == [0, 1, 2, 3, 4, 6, 7]
    assert all(rep.views[k].moved_m < 0.002 for k in rep.accepted)


def test_reported_camera_poses_follow_the_corrections() -> None:
    cfg = FusionConfig()
    X, errors, measured = _scan(4, n_views=4)
    poses = []
    for E in errors:
        T = np.eye(4)
        T[:3, :3] = rotation([1, 0, 0], -90)
        T[:3, 3] = [0.0, 0.1, 0.45]
        poses.append(E @ T)
    rep = register_views([registration_cloud(k, m, cfg) for k, m in enumerate(measured)], cfg, poses)
    for v in rep.views:
        assert np.allclose(v.T_base_camera, v.correction @ poses[v.view])
        assert v.camera_shift_m == pytest.approx(np.linalg.norm(v.T_base_camera[:3, 3] - poses[v.view][:3, 3]))


def test_empty_and_sparse_views_are_reported_not_raised() -> None:
    cfg = FusionConfig()
    assert register_views([], cfg).accepted == []
    rep = register_views([None, registration_cloud(1, np.zeros((0, 3)), cfg), registration_cloud(2, np.ones((5, 3)), cfg)],
                         cfg)
    assert rep.accepted == [] and rep.root is None
    assert [v.reason for v in rep.views] == ["no_points", "no_points", "too_few_points"]
    _, _, measured = _scan(5, n_views=1)
    one = register_views([registration_cloud(0, measured[0], cfg)], cfg)
    assert one.accepted == [0] and not one.loop_closed and np.allclose(one.correction(0), np.eye(4))
    nan = registration_cloud(0, np.full((10, 3), np.nan), cfg)
    assert nan.points == 0


def test_rigid_fit_recovers_a_transform() -> None:
    rng = np.random.default_rng(6)
    a = rng.normal(size=(50, 3))
    T = np.eye(4)
    T[:3, :3] = rotation([0.3, -0.2, 1.0], 40.0)
    T[:3, 3] = [1.0, 2.0, -0.5]
    assert np.allclose(rigid_fit(a, apply(T, a)), T, atol=1e-9)


def test_a_sparse_view_does_not_break_the_chain() -> None:
    """View 1 saw only a corner of the object: the views after it overlap it too little, so the chain registers
    them against the largest accepted view instead of rejecting every one of them."""
    cfg = FusionConfig()
    X, errors, measured = _scan(2, mm=2.0, deg=0.5)
    lo = np.quantile(measured[1][:, 2], 0.25)
    measured[1] = measured[1][measured[1][:, 2] < lo]  # the lowest quarter only
    rep = register_views([registration_cloud(k, m, cfg) for k, m in enumerate(measured)], cfg)
    assert rep.accepted == list(range(N_VIEWS)), [(v.view, v.reason, v.fitness) for v in rep.views]
    assert rep.views[2].target == 0 and rep.views[2].fitness > cfg.registration.min_fitness
    assert rep.views[3].target == 2  # and the chain goes on from there
