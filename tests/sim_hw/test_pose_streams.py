"""The simulated camera's depth noise and the oracle segmenter's errors follow the view, not the frame count."""

from __future__ import annotations

import numpy as np
import pytest

from perception.types import CameraIntrinsics, RGBDFrame
from sim_hw.config import SimConfig
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.pose_streams import PoseStreams, pose_key
from sim_hw.sim import build_sim


def _pose(x: float, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = [x, 0.1, 0.5]
    return T


def test_a_pose_keeps_its_stream_whatever_came_before_and_a_repeat_gets_a_fresh_one() -> None:
    a, b = PoseStreams(3, 7), PoseStreams(3, 7)
    first = a.next(_pose(0.2)).uniform(size=4)
    b.next(_pose(0.5))
    b.next(_pose(0.5, 0.3))
    assert np.array_equal(b.next(_pose(0.2)).uniform(size=4), first)
    assert not np.array_equal(a.next(_pose(0.2)).uniform(size=4), first)  # the same view again: fresh noise
    assert pose_key(_pose(0.2)) == pose_key(_pose(0.2 + 2e-4))  # rounded to the millimetre
    assert pose_key(_pose(0.2)) != pose_key(_pose(0.203))
    assert not np.array_equal(PoseStreams(4, 7).next(_pose(0.2)).uniform(size=4), first)
    a.reset()
    assert np.array_equal(a.next(_pose(0.2)).uniform(size=4), first)
    with pytest.raises(ValueError, match="seed"):
        PoseStreams(-1, 7)
    with pytest.raises(ValueError, match="4x4"):
        pose_key(np.eye(3))


def _frame(T: np.ndarray) -> RGBDFrame:
    K = CameraIntrinsics.from_hfov(160, 120, 87.0)
    ids = np.zeros((K.height, K.width), np.uint16)
    cls = np.zeros_like(ids, dtype=np.uint8)
    for n in range(12):  # twelve canes as vertical bars
        ids[10:110, 6 + 12 * n:12 + 12 * n] = n + 1
        cls[10:110, 6 + 12 * n:12 + 12 * n] = 2
    return RGBDFrame(np.zeros((K.height, K.width, 3), np.uint8), np.full((K.height, K.width), 0.3, np.float32), K,
                     T, 0.0, extras={"instance_ids": ids, "class_ids": cls})


def _summary(instances) -> list[tuple]:
    return [(i.class_name, i.id, round(i.score, 9), int(i.mask.sum())) for i in instances]


def test_the_segmenter_gives_a_view_the_same_instances_after_other_frames() -> None:
    a, b = OracleSegmenter("thesis", seed=5), OracleSegmenter("thesis", seed=5)
    view = _frame(_pose(0.3))
    first = _summary(a.segment(view))
    for x in (0.1, 0.15, 0.2):  # a follow-up scan's frames before it, in the other run
        b.segment(_frame(_pose(x)))
    assert _summary(b.segment(view)) == first
    assert _summary(b.segment(_frame(_pose(0.1)))) != _summary(a.segment(_frame(_pose(0.1))))  # a repeat is fresh


def test_the_fake_camera_draws_a_views_depth_noise_from_its_pose() -> None:
    cfg = SimConfig()
    a, b = build_sim(cfg), build_sim(cfg)
    detect = a.robot.named("detect")
    aside = detect.copy()
    aside[0] += 0.3
    a.arm.q = detect.copy()
    depth = a.camera.capture().depth_m
    b.arm.q = aside
    b.camera.capture()
    b.arm.q = detect.copy()
    again = b.camera.capture().depth_m
    assert np.count_nonzero(depth) > 1000
    assert np.array_equal(again, depth)
    assert not np.array_equal(b.camera.capture().depth_m, depth)  # the same view taken again: fresh noise
