"""Single leaves ticked against the fake, one test per status they document: no whole mission around them."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.capture_frame import CaptureDetectFrame
from behaviours.actions.look_at_cut import LookAtCut
from behaviours.actions.plan_move import PlanMove
from behaviours.conditions.is_error import IsError
from behaviours.jobs import ThreadJobs
from planning.tasks import MotionPlanner
from planning.types import FailureReason, PlanResult
from tests.behaviours import leaf_helpers as lh


@pytest.fixture()
def fake(make_fake):
    """The hardware and services of a small mission on the fake, with the mission's blackboard initialised."""
    return make_fake()[0]


def test_plan_move_succeeds_with_a_plan_to_the_named_pose(fake) -> None:
    leaf = lh.leaf(PlanMove("PlanToDetect", "detect"), fake)
    assert lh.tick_until_done(leaf) == Status.SUCCESS
    assert fake.bb.get(keys.PLAN).ok and fake.bb.get(keys.ERROR) is None


@pytest.mark.parametrize("reason", [FailureReason.IK, FailureReason.COLLISION, FailureReason.TIMEOUT])
def test_plan_move_fails_with_the_planners_reason_in_its_error_code(fake, monkeypatch, reason) -> None:
    monkeypatch.setattr(MotionPlanner, "plan_back", lambda self, *a, **k: PlanResult(reason=reason, message="stub"))
    leaf = lh.leaf(PlanMove("PlanToDetect", "detect"), fake)
    assert lh.tick_until_done(leaf) == Status.FAILURE
    assert fake.bb.get(keys.ERROR) == f"plan_failed:{reason.value}"


def test_is_error_gates_on_a_family_or_on_one_kind_of_it(fake) -> None:
    family = lh.leaf(IsError("PlanFailed?", (keys.PLAN_FAILED,)), fake)
    ik_only = lh.leaf(IsError("NoIK?", (keys.with_kind(keys.PLAN_FAILED, FailureReason.IK),)), fake)
    for error, fam, ik in [("plan_failed:ik", Status.SUCCESS, Status.SUCCESS),
                           ("plan_failed:collision", Status.SUCCESS, Status.FAILURE),
                           ("plan_failed", Status.SUCCESS, Status.FAILURE),
                           ("plan_failedx", Status.FAILURE, Status.FAILURE),
                           ("exec_aborted", Status.FAILURE, Status.FAILURE), (None, Status.FAILURE, Status.FAILURE)]:
        fake.bb.set(keys.ERROR, error)
        family.tick_once()
        ik_only.tick_once()
        assert (family.status, ik_only.status) == (fam, ik), error


def test_a_job_leaf_preempted_while_its_job_waits_cancels_it(fake, monkeypatch) -> None:
    """RUNNING -> INVALID (a guard or a parent preempting it): the queued job is cancelled and never runs."""
    jobs = ThreadJobs(workers=1)
    fake.services.jobs = jobs
    release, ran = threading.Event(), []
    blocker = jobs.submit(release.wait)  # the worker is busy: the leaf's job waits in the queue
    monkeypatch.setattr(MotionPlanner, "plan_back", lambda self, *a, **k: ran.append(1) or PlanResult(reason=FailureReason.IK))
    leaf = lh.leaf(PlanMove("PlanToDetect", "detect"), fake)
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    job = leaf._job
    leaf.stop(Status.INVALID)
    release.set()
    blocker.result(timeout=5.0)
    jobs.shutdown()
    assert job.cancelled() and not ran and leaf._job is None


def test_a_leaf_ticked_before_setup_names_itself() -> None:
    leaf = PlanMove("PlanToDetect", "detect")
    with pytest.raises(RuntimeError, match="PlanToDetect: ticked before setup"):
        leaf.tick_once()


def test_capture_detect_frame_succeeds_with_the_segmented_frame_and_its_depth_in_the_scene(fake) -> None:
    fake.bb.set(keys.DETECT_FRAMES, [])
    leaf = lh.leaf(CaptureDetectFrame("CaptureDetect0"), fake)
    before = len(fake.services.scene.layer_points("detect"))
    assert lh.tick_until_done(leaf) == Status.SUCCESS
    ((frame, instances),) = fake.bb.get(keys.DETECT_FRAMES)
    assert frame.depth_m.shape == (240, 424) and instances
    assert len(fake.services.scene.layer_points("detect")) > before


def test_capture_detect_frame_for_the_scene_only_keeps_no_frame_for_the_regions(fake) -> None:
    fake.bb.set(keys.DETECT_FRAMES, [])
    leaf = lh.leaf(CaptureDetectFrame("CaptureDetectUp", for_regions=False), fake)
    assert lh.tick_until_done(leaf) == Status.SUCCESS
    assert fake.bb.get(keys.DETECT_FRAMES) == [] and len(fake.services.scene.layer_points("detect")) > 0


def test_capture_detect_frame_retries_one_attempt_a_tick_then_fails_with_camera_failed(make_fake) -> None:
    runner, sim = make_fake(["camera_drop@p=1.0"])
    leaf = lh.leaf(CaptureDetectFrame("CaptureDetect0", retries=3), runner)
    statuses = []
    for _ in range(3):
        leaf.tick_once()
        statuses.append(leaf.status)
    assert statuses == [Status.RUNNING, Status.RUNNING, Status.FAILURE]
    assert runner.bb.get(keys.ERROR) == keys.CAMERA_FAILED and leaf._tries == 3
    assert runner.bb.get(keys.LAST_FAILURE)["step"] == "CaptureDetect0"


def test_look_at_cut_keeps_the_depth_from_where_the_shears_are(fake) -> None:
    leaf = lh.leaf(LookAtCut("LookAtCut"), fake)
    assert lh.tick_until_done(leaf) == Status.SUCCESS
    view = fake.bb.get(keys.CUT_VIEW)
    assert view is not None and view.depth_m.shape == (240, 424)
    T = fake.services.robot.fk(fake.hardware.arm.joint_state().q, "camera_color_optical_frame")
    assert np.allclose(view.T_base_camera, T, atol=1e-6)


def test_look_at_cut_without_a_frame_fails_with_camera_failed_and_leaves_no_view(make_fake) -> None:
    runner, sim = make_fake(["camera_drop@p=1.0"])
    runner.bb.set(keys.CUT_VIEW, "stale")
    leaf = lh.leaf(LookAtCut("LookAtCut"), runner)
    assert lh.tick_until_done(leaf) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.CAMERA_FAILED and runner.bb.get(keys.CUT_VIEW) is None
