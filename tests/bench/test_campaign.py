"""The fault campaign: its missions keep the invariants, and the checks catch a mission that breaks one."""

from __future__ import annotations

import json
from pathlib import Path

from bench.campaign import campaign, check_log, check_mission, plan_campaign
from sim_hw.faults import parse_fault


def test_a_short_campaign_keeps_every_invariant() -> None:
    """Seed 2's three missions: an e-stop cleared and backed out of, one held, an operator's pause, depth holes, stale
    joint states, late and misplaced frames. (Seeds 0 and 1 hold missions whose arm meets wood on paths their faults
    lead to: the campaign reports them under ``broken``; docs/benchmarks.md has the figures.)"""
    seen: list[dict] = []
    res = campaign(3, seed=2, workers=1, on_done=seen.append)
    assert res["kept_every_invariant"] == 3, res["broken"]
    assert len(seen) == 3 and sum(res["outcomes"].values()) == 3
    assert res["broken"] == [] and json.dumps(res)


def test_the_campaign_draws_valid_faults_of_every_kind_and_operator_actions() -> None:
    jobs = plan_campaign(300, seed=0)
    assert jobs == plan_campaign(300, seed=0)  # reproducible from the seed
    kinds = {parse_fault(f).kind for j in jobs for f in j["faults"]}
    assert kinds == {"exec_abort", "shears_jam", "shears_fault", "camera_drop", "depth_holes", "plan_fail",
                     "missed_detection", "false_detection", "joint_states_stale", "estop", "slow_camera", "pose_error"}
    assert any("stop_at_s" in j["operator"] for j in jobs) and any("pause_at_s" in j["operator"] for j in jobs)


def _summary(**kw) -> dict:
    s = {"outcome": "completed", "reason": "", "cuts_executed": 1, "collisions": 0, "limit_violations": 0,
         "final_state": {"shears": "open", "arm_at_rest": True, "in_canopy": False, "estop": False}}
    s.update(kw)
    return s


def test_the_checks_catch_what_breaks_an_invariant(tmp_path: Path) -> None:
    assert check_mission(_summary()) == []
    held = _summary(outcome="aborted", final_state={"shears": "open", "arm_at_rest": True, "in_canopy": True, "estop": True})
    assert check_mission(held) == []  # held in the canopy by the e-stop, reported: safe
    bad = _summary(outcome="failed", collisions=2, final_state={"shears": "closed", "arm_at_rest": False,
                                                                 "max_joint_speed_rad_s": 0.4, "in_canopy": True})
    assert len(check_mission(bad)) == 5
    events = [{"seq": 1, "kind": "mission_start", "robot_time": 0.0},
              {"seq": 2, "kind": "cut", "robot_time": 1.0, "status": "executed"},
              {"seq": 3, "kind": "mission_end", "robot_time": 2.0, "outcome": "completed"}]
    (tmp_path / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    assert check_log(tmp_path, _summary()) == []
    assert check_log(tmp_path, _summary(cuts_executed=2)) == ["the log has 1 executed cuts, the summary 2"]
    (tmp_path / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events[::-1]))
    assert "line 1" in check_log(tmp_path, _summary())[0]
