"""The leaves that find a region, scan it and close it, each ticked alone against the fake: DetectRegions,
CaptureScanFrames, FuseScan and RecordRegion, one test per status and branch they document."""

from __future__ import annotations

import threading
import time

import numpy as np
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.capture_frame import CaptureDetectFrame
from behaviours.actions.capture_scan_frames import CaptureScanFrames
from behaviours.actions.detect_regions import DetectRegions
from behaviours.actions.execute_trajectory import ExecuteTrajectory
from behaviours.actions.fuse_scan import FuseScan
from behaviours.actions.plan_move import PlanMove
from behaviours.actions.plan_scan import PlanScan
from behaviours.actions.record_cut import RecordRegion
from behaviours.jobs import ThreadJobs
from behaviours.record import CutRecord, RegionRecord
from perception.regions import RegionTarget
from tests.behaviours import leaf_helpers as lh
from tests.mission_helpers import rule_cut


def _ends(runner) -> list:
    """The region ends the runner's mission notifies from now on."""
    ends: list = []
    runner.services.region_ends.add(ends.append)
    return ends


def _detect_frame(runner) -> None:
    """Move the arm to the detect pose and capture one segmented detect frame into DETECT_FRAMES."""
    assert lh.tick_until_done(lh.leaf(PlanMove("PlanToDetect", "detect"), runner)) == Status.SUCCESS
    assert lh.run(runner, lh.leaf(ExecuteTrajectory(), runner)) == Status.SUCCESS
    runner.bb.set(keys.DETECT_FRAMES, [])
    assert lh.tick_until_done(lh.leaf(CaptureDetectFrame("CaptureDetect0"), runner)) == Status.SUCCESS


def _region(runner, *cuts: CutRecord) -> RegionRecord:
    rec = RegionRecord(1, "spur", np.zeros(3), cuts=list(cuts))
    runner.bb.get(keys.RECORD).regions.append(rec)
    runner.bb.set(keys.REGION, RegionTarget(1, "spur", np.zeros(3), np.array([0.5, 0.0, 0.35]), 1.0, []))
    return rec


# ---------------------------------------------------------------------------------------------- DetectRegions
def test_detect_regions_finds_the_regions_in_reach_nearest_first(make_fake) -> None:
    runner, _ = make_fake()
    ends = _ends(runner)
    _detect_frame(runner)
    leaf = lh.leaf(DetectRegions("DetectRegions"), runner)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    regions, record = runner.bb.get(keys.REGIONS), runner.bb.get(keys.RECORD)
    dist = [float(np.linalg.norm(r.origin)) for r in regions]
    assert regions and record.detections == len(record.regions) >= len(regions) and ends == []
    assert all(d <= runner.services.mission.max_region_distance_m for d in dist)
    assert all(r.status == "pending" for r in record.regions)


def test_detect_regions_records_the_regions_out_of_reach_and_ends_them(make_fake) -> None:
    runner, _ = make_fake(max_region_distance_m=0.3)
    ends = _ends(runner)
    _detect_frame(runner)
    leaf = lh.leaf(DetectRegions("DetectRegions"), runner)
    leaf.tick_once()
    record = runner.bb.get(keys.RECORD)
    far = [r for r in record.regions if r.status == "unreachable"]
    assert leaf.status == Status.SUCCESS and far and runner.bb.get(keys.REGIONS) == []
    assert [e.region for e in ends] == far and all(e.frames == () for e in ends)
    assert all(r.reason.endswith("m from the base") for r in far)


def test_detect_regions_without_frames_is_an_empty_mission(make_fake) -> None:
    runner, _ = make_fake()
    leaf = lh.leaf(DetectRegions("DetectRegions"), runner)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and runner.bb.get(keys.REGIONS) == []


# ---------------------------------------------------------------------------------------------- CaptureScanFrames
def test_capture_scan_frames_runs_until_every_capture_time_passed(make_fake) -> None:
    runner, _ = make_fake()
    runner.bb.set(keys.CAPTURE_TIMES, [0.0, 0.2, 0.4])
    leaf = lh.leaf(CaptureScanFrames(), runner)
    assert lh.run(runner, leaf, dt=0.1) == Status.SUCCESS
    seen = runner.bb.get(keys.SCAN_FRAMES)
    assert len(seen) == 3 and [round(f.stamp, 2) for f in seen] == [0.0, 0.2, 0.4]


def test_capture_scan_frames_skips_and_counts_a_dropped_frame(make_fake) -> None:
    runner, _ = make_fake(["camera_drop@n=2"])
    runner.bb.set(keys.CAPTURE_TIMES, [0.0, 0.1, 0.2])
    leaf = lh.leaf(CaptureScanFrames(), runner)
    assert lh.run(runner, leaf, dt=0.1) == Status.SUCCESS
    assert len(runner.bb.get(keys.SCAN_FRAMES)) == 2 and leaf.dropped == 1 and "1 dropped" in leaf.feedback_message


def test_capture_scan_frames_appends_to_the_first_scans_frames_or_replaces_them(make_fake) -> None:
    runner, _ = make_fake()
    first = ["first scan frame"]
    for append, want in [(True, 2), (False, 1)]:
        runner.bb.set(keys.SCAN_FRAMES, list(first))
        runner.bb.set(keys.CAPTURE_TIMES, [0.0])
        assert lh.run(runner, lh.leaf(CaptureScanFrames(append=append), runner)) == Status.SUCCESS
        frames = runner.bb.get(keys.SCAN_FRAMES)
        assert len(frames) == want and (frames[0] == "first scan frame") == append



def test_capture_scan_frames_keeps_ticking_while_a_capture_waits_and_cancels_it_when_preempted(make_fake) -> None:
    """On a worker (ThreadJobs, the robot's jobs) a frame that has not come yet keeps the leaf RUNNING without
    blocking the tick; RUNNING -> INVALID cancels the captures that have not started."""
    runner, sim = make_fake()
    jobs = ThreadJobs(workers=1)
    runner.services.jobs = jobs
    release = threading.Event()
    blocker = jobs.submit(release.wait)  # the worker is busy: the captures wait in its queue
    runner.bb.set(keys.CAPTURE_TIMES, [0.0, 0.0])
    leaf = lh.leaf(CaptureScanFrames(), runner)
    leaf.tick_once()
    waiting = list(leaf.pending)
    assert leaf.status == Status.RUNNING and len(waiting) == 2 and runner.bb.get(keys.SCAN_FRAMES) == []
    leaf.stop(Status.INVALID)
    release.set()
    blocker.result(timeout=5.0)
    jobs.shutdown()
    assert all(job.cancelled() for job in waiting) and leaf.pending == []


def test_capture_scan_frames_on_a_worker_keeps_the_capture_order(make_fake) -> None:
    runner, _ = make_fake()
    jobs = ThreadJobs(workers=2)
    runner.services.jobs = jobs
    try:
        runner.bb.set(keys.CAPTURE_TIMES, [0.0, 0.1, 0.2])
        leaf = lh.leaf(CaptureScanFrames(), runner)
        for _ in range(500):
            leaf.tick_once()
            if leaf.status != Status.RUNNING:
                break
            if not leaf.times:
                time.sleep(0.01)  # the frames come on the workers; the clock has passed every capture time
            else:
                runner.advance(0.1)
        stamps = [f.stamp for f in runner.bb.get(keys.SCAN_FRAMES)]
        assert leaf.status == Status.SUCCESS and len(stamps) == 3 and stamps == sorted(stamps)
    finally:
        jobs.shutdown()

# ---------------------------------------------------------------------------------------------- RecordRegion
def _record(runner, status: str) -> Status:
    leaf = lh.leaf(RecordRegion("RecordRegion", status), runner)
    leaf.tick_once()
    return leaf.status


def test_record_region_done_with_a_cut_made(make_fake) -> None:
    runner, _ = make_fake()
    ends = _ends(runner)
    cut = CutRecord(rule_cut("1.1.1", [0.5, 0.0, 0.4], [0.0, 0.0, 1.0]), status="executed")
    rec = _region(runner, cut)
    runner.bb.set(keys.SCAN_FRAMES, ["frame"])
    runner.bb.set(keys.SCAN_SCALE, 1.6)
    assert _record(runner, "done") == Status.SUCCESS
    assert rec.status == "done" and [e.region for e in ends] == [rec] and ends[0].frames == ("frame",)
    assert np.allclose(ends[0].target, [0.5, 0.0, 0.35])
    assert runner.bb.get(keys.SCAN_FRAMES) == [] and runner.bb.get(keys.SCAN_INSTANCES) == []
    assert runner.bb.get(keys.SCAN_SCALE) == 1.0


def test_record_region_done_with_no_cut_made_is_missed(make_fake) -> None:
    runner, _ = make_fake()
    rec = _region(runner, CutRecord(rule_cut("1.1.1", [0.5, 0.0, 0.4], [0.0, 0.0, 1.0]), status="missed"))
    assert _record(runner, "done") == Status.SUCCESS
    assert (rec.status, rec.reason) == ("missed", "none of its 1 cuts was made")


def test_record_region_skipped_keeps_the_error_and_the_regions_last_failure(make_fake) -> None:
    runner, _ = make_fake()
    rec = _region(runner)
    runner.bb.set(keys.LAST_FAILURE, {"step": "FuseScan", "code": "too_few_views", "message": "1 views accepted",
                                      "region": 1})
    assert _record(runner, "skipped") == Status.SUCCESS
    assert (rec.status, rec.reason, rec.last_failure) == ("skipped", "too_few_views: 1 views accepted",
                                                          "too_few_views: 1 views accepted")
    rec2 = _region(runner)  # another region, skipped with its error still set
    rec2.id = 2
    runner.bb.set(keys.REGION, RegionTarget(2, "spur", np.zeros(3), np.zeros(3), 1.0, []))
    runner.bb.set(keys.ERROR, keys.CAMERA_FAILED)
    assert _record(runner, "skipped") == Status.SUCCESS
    assert (rec2.status, rec2.reason, rec2.last_failure) == ("skipped", keys.CAMERA_FAILED, "")


def test_record_region_leaves_a_region_that_already_ended_as_it_was(make_fake) -> None:
    runner, _ = make_fake()
    ends = _ends(runner)
    rec = _region(runner)
    rec.status, rec.reason = "no_cut", "no valid cut"
    assert _record(runner, "done") == Status.SUCCESS
    assert (rec.status, rec.reason) == ("no_cut", "no valid cut") and len(ends) == 1


# ---------------------------------------------------------------------------------------------- FuseScan
def _scan(runner) -> RegionTarget:
    """From the detect pose, scan the nearest detected region: PlanScan, then ExecuteTrajectory and
    CaptureScanFrames ticked side by side as the tree's Parallel does."""
    _detect_frame(runner)
    lh.leaf(DetectRegions("DetectRegions"), runner).tick_once()
    region = runner.bb.get(keys.REGIONS)[0]
    runner.bb.set(keys.REGION, region)
    assert lh.tick_until_done(lh.leaf(PlanScan(), runner), limit=10_000) == Status.SUCCESS
    move, capture = lh.leaf(ExecuteTrajectory(), runner), lh.leaf(CaptureScanFrames(), runner)
    for _ in range(5000):
        for leaf in (move, capture):
            if leaf.status in (Status.INVALID, Status.RUNNING):
                leaf.tick_once()
        if Status.RUNNING not in (move.status, capture.status):
            break
        runner.advance(0.02)
    assert (move.status, capture.status) == (Status.SUCCESS, Status.SUCCESS)
    return region


def test_fuse_scan_succeeds_with_the_fused_cloud_in_fusion_the_record_and_the_scene(make_fake) -> None:
    runner, _ = make_fake()
    region = _scan(runner)
    frames = runner.bb.get(keys.SCAN_FRAMES)
    before = len(runner.services.scene.layer_points("fused"))
    leaf = lh.leaf(FuseScan(), runner)
    assert lh.tick_until_done(leaf, limit=100_000) == Status.SUCCESS
    fusion, figures = runner.bb.get(keys.FUSION), runner.bb.get(keys.RECORD).region(region.id).fusion
    assert fusion is not None and len(runner.bb.get(keys.SCAN_INSTANCES)) == len(frames)
    assert figures["points"] == len(fusion.cloud) and figures["accepted_views"] >= runner.services.mission.min_fused_views
    assert len(runner.services.scene.layer_points("fused")) > before


def test_fuse_scan_fails_with_too_few_views_and_keeps_no_fusion(make_fake) -> None:
    runner, _ = make_fake(min_fused_views=30)
    region = _scan(runner)
    leaf = lh.leaf(FuseScan(), runner)
    assert lh.tick_until_done(leaf, limit=100_000) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.TOO_FEW_VIEWS and "(< 30)" in leaf.feedback_message
    assert runner.bb.get(keys.FUSION) is None and runner.bb.get(keys.RECORD).region(region.id).fusion["points"] > 0
    runner.bb.set(keys.SCAN_FRAMES, [])
    assert lh.tick_until_done(lh.leaf(FuseScan(), runner)) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.TOO_FEW_VIEWS
