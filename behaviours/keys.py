"""Every blackboard key the mission tree uses, and the error codes recovery branches are gated on."""

from __future__ import annotations

# ---------------------------------------------------------------------------------------------- keys
DETECT_FRAMES = "/mission/detect_frames"  # list[tuple[RGBDFrame, list[Instance]]]: what the detect poses saw
REGIONS = "/mission/regions"  # list[RegionTarget], nearest first
REGION = "/mission/region"  # RegionTarget being pruned
SCAN_SCALE = "/mission/scan_scale"  # float: square-pattern scale (1 = thesis' +-10 / +-5 deg), widened on rescan
PLAN = "/mission/plan"  # PlanResult to execute next
CAPTURE_TIMES = "/mission/capture_times"  # list[float]: trajectory times (s) of the scan frames
SCAN_FRAMES = "/mission/scan_frames"  # list[RGBDFrame] captured during the scan
SCAN_INSTANCES = "/mission/scan_instances"  # list[list[Instance]]: the segmentation of each scan frame
FUSION = "/mission/fusion"  # FusionResult of the current region
FOLLOW_UP = "/mission/follow_up"  # np.ndarray (3,) | None: where a follow-up scan of the region should look (base_link)
SECOND_LOOK = "/mission/second_look"  # float | None: the region wants a second look, its pattern this many times wider
CUTS = "/mission/cuts"  # list[CutRecord] ordered for the current region
CUT = "/mission/cut"  # CutRecord of the cut being executed
CUT_ATTEMPT = "/mission/cut_attempt"  # int: 0 best pose, 1 skip the first ranked pose, 2 sampling transits
ENGAGED = "/mission/engaged"  # np.ndarray (k, 3) | None: the cut point the shears are on, then the points the jaws
# were allowed to touch on the way in (a previous cut they came from), base_link: leaving retraces the way in
CUT_VIEW = "/mission/cut_view"  # DepthView | None: the camera's depth from where the shears made the current cut
ERROR = "/mission/error"  # str | None: the error code the last failing step wrote
LAST_FAILURE = "/mission/last_failure"  # dict | None: the last step that failed (step, code, message, region id or None);
# unlike ERROR, steps that succeed after it leave it: the region's end and the mission's end report it
PAUSED = "/operator/paused"  # bool: the operator paused the mission
STOP = "/operator/stop"  # dict | None: why the mission is stopping ({"outcome", "reason"}): an operator's stop, a signal,
# the timeout or an internal error (the runner), an e-stop, an arm fault or a failed step (the safe stop); once set it
# stays set: the mission never resumes on its own
RECORD = "/mission/record"  # MissionRecord: what happened, region by region

ALL_KEYS = (DETECT_FRAMES, REGIONS, REGION, SCAN_SCALE, PLAN, CAPTURE_TIMES, SCAN_FRAMES, SCAN_INSTANCES, FUSION,
            FOLLOW_UP, SECOND_LOOK, CUTS, CUT, CUT_ATTEMPT, ENGAGED, CUT_VIEW, ERROR, LAST_FAILURE, PAUSED, STOP,
            RECORD)

# ---------------------------------------------------------------------------------------------- error codes
TOO_FEW_VIEWS = "too_few_views"  # fusion accepted fewer views than required
PLAN_FAILED = "plan_failed"  # a planner found no trajectory; the planner's reason follows: "plan_failed:ik"
EXEC_ABORTED = "exec_aborted"  # the arm aborted a motion (controller, tracking error)
SHEARS_JAMMED = "shears_jammed"  # the shears reported a jam while closing
SHEARS_FAULT = "shears_fault"  # the shears could not be opened or closed for another reason
CAMERA_FAILED = "camera_failed"  # no frame could be captured
NO_VALID_CUT = "no_valid_cut"  # the rules produced no cut that can be planned
HARDWARE_FAULT = "hardware_fault"  # e-stop or arm fault


def with_kind(code: str, kind: object) -> str:
    """``code`` with the kind of failure that raised it, ``"code:kind"`` (``plan_failed:collision``): a recovery gated
    on the family (``plan_failed``) catches every kind, one gated on ``plan_failed:ik`` only that one."""
    return f"{code}:{kind}"


def matches(error: str | None, code: str) -> bool:
    """Whether the error code ``error`` is ``code`` or one of its kinds (``code:kind``)."""
    return error is not None and (error == code or error.startswith(code + ":"))
