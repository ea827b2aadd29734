"""Every early end of a mission goes through the tree's one safe stop: a signal (also in the middle of a long tick),
the timeout, an internal error, an e-stop (held, or cleared and backed out of); a pause holds without the timeout
running."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from hardware.interfaces import ShearsState
from mission.report import read_events
from tests.mission_helpers import run_mission, simple_rules, small_config


def _safe(result, sim) -> None:
    """The arm at rest, the shears open, nothing hit, no limit broken: what every stop must leave."""
    fs = result.final_state
    assert fs["arm_at_rest"] and np.all(sim.arm.qd == 0), fs
    assert fs["shears"] == "open" and sim.shears.state() == ShearsState.OPEN, fs
    assert sim.world.collisions == [] and sim.arm.violations == []


@pytest.mark.serial  # signals this process and times the answer in wall time
def test_sigint_during_a_close_opens_the_shears_and_leaves_the_arm_at_rest_out_of_the_canopy() -> None:
    sent: list[float] = []

    def operator(runner) -> None:
        if not sent and runner.hardware.shears.state() == ShearsState.CLOSING:
            sent.append(runner.hardware.clock.now())
            os.kill(os.getpid(), signal.SIGINT)

    from mission.sim_mission import build_sim_mission

    before = signal.getsignal(signal.SIGINT)  # ignored where the suite runs in a shell's background job
    runner, sim, log = build_sim_mission(small_config(), rules=simple_rules)
    with runner.signals_stop():
        result = runner.run(on_tick=operator)
    log.close()
    assert sent, "no close was seen"
    assert result.outcome == "stopped" and result.reason == "stopped by SIGINT", result.reason
    _safe(result, sim)
    assert not result.final_state["in_canopy"]  # backed out along the tool axis
    assert [c.outcome for c in sim.world.cuts] == []  # the close was opened before it cut
    assert signal.getsignal(signal.SIGINT) is before  # the handlers are given back


@pytest.mark.serial  # signals this process and times the answer in wall time
def test_a_signal_cuts_a_long_tick_short() -> None:
    """The rules take 30 s (a tick that blocks, as on a slow machine); SIGTERM 0.3 s into it stops the mission at
    once: the next tick is the safe stop's."""
    marks: dict[str, float] = {}

    def slow_rules(fusion, region, regions, views=None):
        marks["signal"] = time.monotonic() + 0.3
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM)).start()
        time.sleep(30.0)
        raise AssertionError("the signal did not cut the rules short")

    def after_tick(runner) -> None:
        if "signal" in marks and "next_tick" not in marks:
            marks["next_tick"] = time.monotonic()

    from mission.sim_mission import build_sim_mission

    runner, sim, log = build_sim_mission(small_config(), rules=slow_rules)
    t0 = time.monotonic()
    with runner.signals_stop():
        result = runner.run(on_tick=after_tick)
    log.close()
    assert result.outcome == "stopped" and result.reason == "stopped by SIGTERM", result.reason
    assert marks["next_tick"] - marks["signal"] < 0.5, marks
    assert time.monotonic() - t0 < 25.0
    _safe(result, sim)


def test_the_timeout_stops_safely() -> None:
    cfg = small_config()
    cfg.mission.timeout_s = 30.0
    result, sim, _ = run_mission(cfg)
    assert result.outcome == "timeout" and result.reason == "robot time beyond 30 s"
    assert 30.0 < result.robot_time_s < 30.0 + cfg.mission.safe_stop_timeout_s
    _safe(result, sim)


def test_an_internal_error_stops_safely_and_is_logged_with_its_traceback(tmp_path) -> None:
    def broken_rules(fusion, region, regions, views=None):
        raise TypeError("unsupported operand")  # a bug, not a refusal (ValueError) the tree recovers from

    result, sim, _ = run_mission(rules=broken_rules, report_dir=tmp_path / "rep")
    assert result.outcome == "failed" and result.reason == "internal error: TypeError: unsupported operand"
    _safe(result, sim)
    events = read_events(tmp_path / "rep")
    err = next(e for e in events if e["kind"] == "internal_error")
    assert "broken_rules" in err["traceback"]
    assert events[-1]["kind"] == "final_state" and events[-1]["arm_at_rest"]


def test_an_estop_holds_the_arm_until_it_is_cleared_then_backs_out() -> None:
    result, sim, _ = run_mission(faults=["estop@cut=1,clear=5"])
    assert result.outcome == "aborted" and result.reason == "e-stop"
    assert not sim.arm.health().estop
    _safe(result, sim)
    assert not result.final_state["in_canopy"]
    assert [c.outcome for c in sim.world.cuts] == []
    held, _, _ = run_mission(faults=["estop@cut=1"])  # never cleared: the arm holds in the canopy, blades open
    assert held.outcome == "aborted" and held.final_state["estop"] and held.final_state["in_canopy"]
    assert held.final_state["shears"] == "open" and held.final_state["arm_at_rest"]


def test_a_long_pause_holds_without_running_the_timeout_or_flooding_the_log(tmp_path) -> None:
    """A pause paces the fake to wall time: held 15 s, beyond the mission's
    timeout were it counted, the mission ends as unpaused, its robot time less the pause the same, the held ticks
    (about 300) not logged one by one."""
    plain, _, _ = run_mission()
    cfg = small_config()
    cfg.mission.timeout_s = plain.robot_time_s + 10.0  # 15 s paused would be beyond it, were it counted
    state: dict[str, float] = {}

    def operator(runner) -> None:
        if "paused" not in state and runner.record.detections:
            runner.pause()
            state["paused"] = time.monotonic()
        elif "paused" in state and "resumed" not in state and time.monotonic() - state["paused"] >= 15.0:
            runner.resume()
            state["resumed"] = time.monotonic()

    result, sim, _ = run_mission(cfg, report_dir=tmp_path / "rep", on_tick=operator)
    assert result.outcome == plain.outcome and result.finished, result.reason
    assert 12.5 < result.paused_s <= 15.5
    assert abs(result.robot_time_s - result.paused_s - plain.robot_time_s) < 0.2
    events = read_events(tmp_path / "rep")
    ops = [i for i, e in enumerate(events) if e["kind"] == "operator"]
    assert [events[i]["action"] for i in ops] == ["pause", "resume"]
    resumed_at = events[ops[1]]["robot_time"]
    held = [e for e in events if e["kind"] == "tick" and resumed_at - result.paused_s + 0.1 < e["robot_time"] < resumed_at]
    assert len(held) <= 2, len(held)  # the held ticks are not logged one by one


@pytest.mark.serial  # signals this process and times the answer in wall time
def test_a_stop_while_the_safe_stop_waits_for_the_estop_cuts_the_wait_short() -> None:
    sent: list[float] = []

    def operator(runner) -> None:
        tip = runner.tree.tip()
        if not sent and tip is not None and tip.name == "WaitForArmClear":
            sent.append(runner.hardware.clock.now())
            os.kill(os.getpid(), signal.SIGINT)

    from mission.sim_mission import build_sim_mission

    runner, sim, log = build_sim_mission(small_config(), faults=["estop@cut=1"], rules=simple_rules)
    with runner.signals_stop():
        result = runner.run(on_tick=operator)
    log.close()
    assert sent and result.robot_time_s < sent[0] + 1.0  # not the 60 s wait
    assert result.outcome == "aborted" and "the safe stop was cut short: stopped by SIGINT" in result.reason, result.reason
    assert result.final_state["shears"] == "open" and result.final_state["estop"]
