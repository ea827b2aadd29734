"""Factories of the mission tree (no I/O: every tree renders offline with ``vineprune tree``).

    Mission (root, Sequence, memory off: the hardware is checked every tick)
    ├── MonitorHardware                    writes /hardware/ok
    └── MissionOrSafeStop (Selector)
        ├── SafetyGuard (EternalGuard: /hardware/ok and no /operator/stop)
        │   └── Pruning (Sequence): deploy → detect → for each region → fold → completed
        └── SafeStop: latch the stop, stop, open the shears, back out of the canopy once the arm may move, stopped

The operator's stop, SIGINT / SIGTERM, the mission timeout and an internal error (``mission.runner``), an e-stop, an
arm fault and a failed step all end through the one SafeStop.
"""

from __future__ import annotations

import py_trees
from py_trees.common import Access, Status
from py_trees.composites import Parallel, Selector, Sequence
from py_trees.decorators import EternalGuard, FailureIsSuccess, Retry

from behaviours import keys
from behaviours.actions.apply_follow_up import ApplyFollowUp
from behaviours.actions.apply_rules import ApplyRules
from behaviours.actions.capture_frame import CaptureDetectFrame
from behaviours.actions.capture_scan_frames import CaptureScanFrames
from behaviours.actions.defer_cut import DeferCut
from behaviours.actions.detect_regions import DetectRegions
from behaviours.actions.end_mission import EndMission
from behaviours.actions.execute_trajectory import ExecuteTrajectory
from behaviours.actions.fuse_scan import FuseScan
from behaviours.actions.latch_stop import LatchStop
from behaviours.actions.look_at_cut import LookAtCut
from behaviours.actions.next_cut_attempt import NextCutAttempt
from behaviours.actions.note_recovery import NoteRecovery
from behaviours.actions.operate_shears import CloseShears, OpenShears
from behaviours.actions.plan_cut import PlanCut
from behaviours.actions.plan_move import PlanMove
from behaviours.actions.plan_retreat import PlanRetreat
from behaviours.actions.plan_scan import PlanScan
from behaviours.actions.record_cut import RecordCut, RecordRegion
from behaviours.actions.stop_arm import StopArm
from behaviours.actions.wait_for_arm import WaitUntilArmReady
from behaviours.actions.wait_while_paused import WaitWhilePaused
from behaviours.actions.widen_scan import WidenScan
from behaviours.base import MissionBehaviour
from behaviours.conditions.is_engaged import IsEngaged
from behaviours.conditions.is_error import IsError
from behaviours.conditions.is_set import IsSet
from behaviours.config import MissionConfig
from trees.composites import ForEach, PauseHold, RecoveryNode

HARDWARE_OK = "/hardware/ok"


class MonitorHardware(MissionBehaviour):
    """Every tick: write whether the arm is free of e-stop and faults to /hardware/ok. Always SUCCESS."""

    writes = (HARDWARE_OK,)

    def update(self) -> Status:
        h = self.hardware.arm.health()
        self.bb.set(HARDWARE_OK, h.ok)
        self.feedback_message = "ok" if h.ok else ("e-stop" if h.estop else f"fault: {h.fault}")
        return Status.SUCCESS


def _safe_to_prune(blackboard: py_trees.blackboard.Blackboard) -> bool:
    return bool(blackboard.get(HARDWARE_OK)) and blackboard.get(keys.STOP) is None


def _move(name: str, target: str = "detect", joint_1_offset: float = 0.0, replans: int = 2,
          joint_6_offset: float = 0.0) -> py_trees.behaviour.Behaviour:
    """Plan and execute a move to a named configuration; an aborted motion stops and is re-planned, a plan that failed
    is made again (from where the arm is)."""
    move = PauseHold(f"{name}PauseHold", Sequence(name=name, memory=True, children=[
        PlanMove(f"Plan{name}", target, joint_1_offset, joint_6_offset), ExecuteTrajectory(f"Execute{name}")]))
    replan = Selector(name=f"Replan{name}", memory=True, children=[
        Sequence(name=f"Stop{name}AndReplan", memory=True, children=[
            IsError(f"{name}Aborted?", (keys.EXEC_ABORTED,)), NoteRecovery(f"Note{name}Replan", "replan_after_abort"),
            StopArm(f"Stop{name}")]),
        Sequence(name=f"Plan{name}Again", memory=True, children=[
            IsError(f"{name}PlanFailed?", (keys.PLAN_FAILED,)), NoteRecovery(f"Note{name}PlanAgain", "plan_move_again")]),
    ])
    return RecoveryNode(f"{name}WithReplan", move, replan, max_retries=replans)


def detect_poses(config: MissionConfig) -> list[tuple[float, float]]:
    """(joint_1 offset, joint_6 offset) of every detect pose, in the order the arm visits them: at each yaw
    offset the level pose and the tilted ones, the tilts swept up and down in turn so that the wrist does not
    swing back between yaws."""
    tilts = sorted({0.0, *config.detect_tilts_rad})
    poses: list[tuple[float, float]] = []
    for i, off in enumerate(config.detect_yaw_offsets_rad):
        poses += [(off, t) for t in (tilts if i % 2 == 0 else tilts[::-1])]
    return poses


def create_deploy_subtree(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """Move to each detect pose (``detect_poses``) and capture a frame there. The level poses' frames are
    segmented for the regions; the tilted ones (looking up at the canopy above the cordon) serve the planning scene
    only. A detect pose the arm cannot reach (its move failed after its re-plans) or whose frame is lost is passed over:
    the other poses' frames still find regions (none found: the mission ends with misses)."""
    children: list[py_trees.behaviour.Behaviour] = []
    for i, (off, tilt) in enumerate(detect_poses(config)):
        capture = CaptureDetectFrame(f"CaptureDetect{i}", for_regions=not tilt)
        children.append(FailureIsSuccess(f"SkipDetectPose{i}", Sequence(name=f"DetectPose{i}", memory=True, children=[
            _move(f"ToDetect{i}", "detect", off, joint_6_offset=tilt), capture])))
    children.append(DetectRegions("DetectRegions"))
    return Sequence(name="DeployAndDetect", memory=True, children=children)


def scan_and_fuse(name: str, what: str, plan: PlanScan, capture: CaptureScanFrames, fuse: FuseScan,
                  then: list[py_trees.behaviour.Behaviour] | None = None, when: IsSet | None = None) -> Sequence:
    """The one "scan again" shape every scan of the mission has: (``when`` the blackboard asks for it,) plan the scan,
    execute it while capturing frames (``{what}WhileCapturing``, ``Execute{what}``; a pause stops both and plans the
    scan again from where the arm stopped, ``PauseHold``), fuse them, ``then`` whatever uses the fused cloud."""
    motion = Sequence(name=f"{what}Motion", memory=True, children=[
        plan,
        Parallel(name=f"{what.removesuffix('Scan') or 'Scan'}WhileCapturing",
                 policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True),
                 children=[ExecuteTrajectory(f"Execute{what}"), capture])])
    return Sequence(name=name, memory=True, children=[
        *([when] if when is not None else []),
        PauseHold(f"{what}PauseHold", motion),
        fuse,
        *(then or []),
    ])


def create_scan_subtree(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """Plan the scan, run it while capturing frames, fuse; rescan wider when too few views were accepted."""
    scan = scan_and_fuse("ScanAndFuse", "Scan", PlanScan("PlanScan"), CaptureScanFrames("CaptureScanFrames"),
                         FuseScan("FuseScan"))
    rescan = Sequence(name="RescanWider", memory=True, children=[
        IsError("TooFewViews?", (keys.TOO_FEW_VIEWS,)), WidenScan("WidenScan")])
    return RecoveryNode("ScanWithRescan", scan, rescan, max_retries=config.max_rescans)


def create_second_look_subtree(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """When the rules asked for it (SECOND_LOOK set: a second cut found no point clear of the kept cane): scan the
    region again, centred on its target, with the pattern SECOND_LOOK times wider, fuse both scans and plan the
    region again from them. Never fails: a second look that cannot be planned, executed or fused leaves the first
    plan (an aborted motion leaves the arm where it stopped: the next plan starts from there)."""
    look = scan_and_fuse("SecondLookScan", "SecondLookScan", PlanScan("PlanSecondLookScan", scale_key=keys.SECOND_LOOK),
                         CaptureScanFrames("CaptureSecondLookFrames", append=True),
                         FuseScan("FuseSecondLook", follow_up=True, record_as="second_look"),
                         then=[ApplyRules("ApplySecondLook", second_look=True)],
                         when=IsSet("SecondLookWanted?", keys.SECOND_LOOK))
    return FailureIsSuccess("SecondLookIfAsked", look)


def create_follow_up_subtree(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """When the rules asked for it (FOLLOW_UP set): scan again centred on the kept cane's seen end, fuse both
    scans, place the cuts again. Never fails: a follow-up that cannot be planned, executed or fused leaves the
    first plan's cuts (an aborted motion leaves the arm where it stopped: the next plan starts from there)."""
    follow = scan_and_fuse("FollowUpScan", "FollowUpScan", PlanScan("PlanFollowUpScan", target_key=keys.FOLLOW_UP),
                           CaptureScanFrames("CaptureFollowUpFrames", append=True), FuseScan("FuseFollowUp", follow_up=True),
                           then=[ApplyFollowUp("ApplyFollowUp")], when=IsSet("FollowUpWanted?", keys.FOLLOW_UP))
    return FailureIsSuccess("FollowUpIfAsked", follow)


def create_cut_subtree(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """One cut: plan (next pose, then sampling, on failure), execute (stop and re-plan on an abort), close
    (retract and retry on a jam or a fault the shears report), open, record; a cut no plan reaches is deferred once to
    after the region's later cuts; a cut that still fails is recorded as missed."""
    plan = RecoveryNode("PlanCutWithRecovery", PlanCut("PlanCut"), Sequence(name="NextPlanAttempt", memory=True, children=[
        IsError("PlanFailed?", (keys.PLAN_FAILED,)), NextCutAttempt("NextCutAttempt")]),
        max_retries=config.max_plan_attempts - 1)
    execute = RecoveryNode("ExecuteWithReplan", ExecuteTrajectory("ExecuteCut"), Sequence(name="Replan", memory=True, children=[
        IsError("Aborted?", (keys.EXEC_ABORTED,)), NoteRecovery("NoteReplan", "replan_after_abort"), StopArm("StopArm"),
        PlanCut("ReplanCut")]),
        max_retries=config.max_exec_replans)
    close = RecoveryNode("CloseWithJamRecovery", CloseShears("CloseShears"), Sequence(name="ClearJam", memory=True, children=[
        IsError("JammedOrFaulted?", (keys.SHEARS_JAMMED, keys.SHEARS_FAULT)), NoteRecovery("NoteJam", "retract_retry_after_jam"),
        OpenShears("OpenJammed"), PlanRetreat("PlanJamRetreat"),
        ExecuteTrajectory("ExecuteJamRetreat"), PlanCut("ReplanAfterJam"), ExecuteTrajectory("ReengageAfterJam")]),
        max_retries=config.max_jam_retries)
    look = [FailureIsSuccess("TolerateNoCutView", LookAtCut("LookAtCut"))] if config.look_after_cut else []
    approach = PauseHold("ApproachPauseHold", Sequence(name="ApproachCut", memory=True, children=[plan, execute]))
    steps: list[py_trees.behaviour.Behaviour] = [WaitWhilePaused("PausePoint"), approach, close,
                                                 OpenShears("OpenAfterCut"), *look, RecordCut("CutDone", "executed")]
    if not config.sequential_cuts:  # the thesis' way: back to the detect pose after every cut
        steps.append(_move("BackAfterCut", "detect"))
    attempt = Sequence(name="Cut", memory=True, children=steps)
    defer = Sequence(name="DeferBlockedCut", memory=True, children=[
        IsError("CutUnplannable?", (keys.PLAN_FAILED,)), DeferCut("DeferCut")])
    missed = Sequence(name="MissCut", memory=True, children=[
        FailureIsSuccess("TolerateOpen", OpenShears("OpenAfterMiss")), RecordCut("CutMissed", "missed")])
    return Selector(name="CutOrMiss", memory=True, children=[attempt, defer, missed])


def create_region_subtree(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """One region, nearest first: scan and fuse, plant model and rules (attempted up to ``max_region_attempts``
    times, then the region is skipped), the cuts in order, plan back. Only the perception is attempted again: once
    the cuts have started nothing of the region runs twice (a retried region would cut the stubs its cuts left). A
    move back that fails after its re-plans leaves the arm where it stopped; the next plan (the next region's scan,
    the fold) starts from there, backing out of the cut first while the shears are still on it (ENGAGED)."""
    perceive = Sequence(name="RegionPerception", memory=True, children=[
        WaitWhilePaused("RegionPausePoint"),
        create_scan_subtree(config),
        ApplyRules("ApplyRules"),
        # the optional scans are in the tree only when configured: the rendered tree is the tree that runs
        *([create_second_look_subtree(config)] if config.second_look_scans else []),
        *([create_follow_up_subtree(config)] if config.follow_up_scans else []),
    ])
    work = Sequence(name="Region", memory=True, children=[
        Retry("RegionAttempts", perceive, num_failures=config.max_region_attempts),
        ForEach("ForEachCut", create_cut_subtree(config), keys.CUTS, keys.CUT),
        FailureIsSuccess("TolerateBackFailure", _move("BackToDetect", "detect")),
        RecordRegion("RegionDone", "done"),
    ])
    skip = Sequence(name="SkipRegion", memory=True, children=[
        FailureIsSuccess("TolerateOpenOnSkip", OpenShears("OpenOnSkip")),
        FailureIsSuccess("TolerateBackOnSkip", _move("BackOnSkip", "detect")),
        RecordRegion("RegionSkipped", "skipped")])
    return Selector(name="RegionOrSkip", memory=True, children=[work, skip])


def create_safe_stop_subtree() -> py_trees.behaviour.Behaviour:
    """The one way a mission stops before its end (a stop, a signal, the timeout, an internal error, an e-stop, an arm
    fault, a failed step): latch why (STOP), stop the arm smoothly, open the shears, and when the shears are in the
    canopy wait for the arm to be cleared (``mission.estop_wait_s``) and back out along the tool axis when that is
    collision-free; end the mission with STOP's outcome (FAILURE). With the e-stop never cleared the arm holds where
    it stopped, the blades open."""
    back_out = Selector(name="BackOutIfEngaged", memory=True, children=[
        Sequence(name="BackOut", memory=True, children=[
            IsEngaged("Engaged?"), WaitUntilArmReady("WaitForArmClear"),
            Retry("RetreatAttempts", Sequence(name="Retreat", memory=True, children=[
                PlanRetreat("PlanSafeRetreat"), ExecuteTrajectory("ExecuteSafeRetreat")]), num_failures=3)]),
        py_trees.behaviours.Success("StayPut")])
    return Sequence(name="SafeStop", memory=True, children=[
        LatchStop("LatchStop"),
        StopArm("SafeStopArm"),
        FailureIsSuccess("TolerateSafeOpen", OpenShears("SafeOpenShears")),
        FailureIsSuccess("TolerateBackOut", back_out),
        EndMission("Stopped", "stopped")])


def create_mission_tree(config: MissionConfig | None = None) -> py_trees.behaviour.Behaviour:
    """The whole-vine mission: deploy, detect, every region, fold; guarded by the hardware monitor."""
    config = config or MissionConfig()
    pruning = Sequence(name="Pruning", memory=True, children=[
        create_deploy_subtree(config),
        ForEach("ForEachRegion", create_region_subtree(config), keys.REGIONS, keys.REGION),
        _move("Fold", "fold"),
        EndMission("Completed", "completed"),
    ])
    guard = EternalGuard(name="SafetyGuard", child=pruning, condition=_safe_to_prune,
                         blackboard_keys=[HARDWARE_OK, keys.STOP])
    return Sequence(name="Mission", memory=False, children=[
        MonitorHardware("MonitorHardware"),
        Selector(name="MissionOrSafeStop", memory=False, children=[guard, create_safe_stop_subtree()]),
    ])


def initialise_blackboard() -> py_trees.blackboard.Client:
    """A client that owns every key, with the initial values (the runner calls this before setup)."""
    from behaviours.record import MissionRecord

    c = py_trees.blackboard.Client(name="MissionInit")
    for k in (*keys.ALL_KEYS, HARDWARE_OK):
        c.register_key(key=k, access=Access.WRITE)
    for k in keys.ALL_KEYS:
        c.set(k, None)
    c.set(keys.DETECT_FRAMES, [])
    c.set(keys.REGIONS, [])
    c.set(keys.CUTS, [])
    c.set(keys.SCAN_SCALE, 1.0)
    c.set(keys.CUT_ATTEMPT, 0)
    c.set(keys.PAUSED, False)
    c.set(keys.RECORD, MissionRecord())
    c.set(HARDWARE_OK, True)
    return c
