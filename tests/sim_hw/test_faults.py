from __future__ import annotations

import numpy as np
import pytest

from hardware.interfaces import CameraError, HardwareError, MotionStatus, ShearsState
from planning.timing import ptp_trajectory
from sim_hw.config import BaseConfig
from sim_hw.faults import FaultPlan, FaultSpecError, parse_fault
from tests.simtools import Q_WORK, run_until_done, small_sim, tcp_world, vine_through


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("shears_jam", "expected KIND@key=value"),
        ("laser_fire@p=0.1", "unknown kind 'laser_fire'"),
        ("shears_jam@q=0.1", "takes triggers p, n, t, cut, not 'q'"),
        ("shears_jam@p=1.5", "p must be in"),
        ("shears_jam@p=abc", "p expects a non-negative number"),
        ("exec_abort@cut=0", "cut expects a positive integer"),
        ("exec_abort@n=1,t=3", "exactly one of the triggers"),
        ("estop@p=0.1", "estop takes triggers t"),
        ("camera_drop@", "exactly one of the triggers"),
        ("slow_camera@p=1,lag=0", "lag expects a positive number of seconds"),
        ("pose_error@n=1,by=20", "by must be at most 10"),
        ("camera_drop@p=1,lag=0.2", "camera_drop takes triggers p, n, t, cut, not 'lag'"),
    ],
)
def test_bad_fault_strings_say_why(text: str, message: str) -> None:
    with pytest.raises(FaultSpecError, match=message):
        parse_fault(text)


def test_good_fault_strings_parse() -> None:
    assert parse_fault("exec_abort@cut=2").cut == 2
    assert parse_fault("shears_jam@p=0.2").p == 0.2
    assert parse_fault("camera_drop@p=0.1").p == 0.1
    assert parse_fault("estop@t=40").t == 40.0
    assert parse_fault("exec_abort@n=3,at=0.25").at == 0.25
    assert parse_fault("slow_camera@p=0.5,lag=0.2").lag == 0.2
    assert parse_fault("pose_error@n=2,by=0.03").by == 0.03


def _go(sim, name: str):
    m = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named(name)))
    run_until_done(sim, m)
    return m


def test_exec_abort_on_the_nth_motion_stops_smoothly_part_way() -> None:
    sim = small_sim(faults=["exec_abort@n=2"])
    assert _go(sim, "detect").status() == MotionStatus.SUCCEEDED
    m = _go(sim, "fold")
    assert m.status() == MotionStatus.ABORTED and m.error == "injected abort"
    assert 0.4 < m.progress() < 0.9
    assert np.all(sim.arm.qd == 0) and sim.arm.violations == []
    assert not np.allclose(sim.arm.q, sim.robot.named("fold"), atol=1e-3)
    assert _go(sim, "fold").status() == MotionStatus.SUCCEEDED  # re-plan from where the arm is: works
    assert [f.kind for f in sim.faults.fired] == ["exec_abort"]


def test_exec_abort_at_cut_k_hits_the_motion_toward_cut_k() -> None:
    sim = _probe_sim(["exec_abort@cut=2"])  # the arm starts with the blades on the probe cane
    run_until_done(sim, sim.shears.close())  # cut 1
    run_until_done(sim, sim.shears.open())
    assert _go(sim, "detect").status() == MotionStatus.SUCCEEDED  # not toward a cut: untouched
    back = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, Q_WORK))  # toward cut 2
    run_until_done(sim, back)
    assert back.status() == MotionStatus.ABORTED and back.error == "injected abort"


def _probe_sim(faults: list[str] | None = None, seed: int = 0):
    from planning.robot_model import RobotModel

    base = BaseConfig()
    T = tcp_world(RobotModel(), Q_WORK, base)
    return small_sim(vine_through(T), faults=faults, seed=seed, base=base, q0=Q_WORK)


def test_shears_jam_faults_without_cutting_and_open_clears_it() -> None:
    sim = _probe_sim(["shears_jam@n=1"])
    organs = set(sim.vine.organs)
    a = sim.shears.close()
    run_until_done(sim, a)
    assert a.status() == MotionStatus.ABORTED and a.error == "jammed"
    assert sim.shears.state() == ShearsState.FAULT and sim.shears.fault() == "jammed"
    assert set(sim.vine.organs) == organs and sim.world.cuts[-1].outcome == "jam"
    with pytest.raises(HardwareError, match="open them first"):
        sim.shears.close()
    run_until_done(sim, sim.shears.open())
    assert sim.shears.state() == ShearsState.OPEN and sim.shears.fault() is None
    a = sim.shears.close()  # the retry cuts
    run_until_done(sim, a)
    assert a.status() == MotionStatus.SUCCEEDED and sim.world.cuts[-1].outcome == "cut"


def test_probabilistic_faults_are_reproducible_with_the_seed() -> None:
    def pattern(seed: int) -> list[bool]:
        plan = FaultPlan.parse(["shears_jam@p=0.3"], seed=seed)
        return [plan.opportunity("shears_jam", 0.0) is not None for _ in range(200)]

    assert pattern(1) == pattern(1)
    assert pattern(1) != pattern(2)
    assert 0.2 < np.mean(pattern(1)) < 0.4


def test_camera_drop() -> None:
    sim = small_sim(faults=["camera_drop@n=1"])
    with pytest.raises(CameraError, match="frame dropped"):
        sim.camera.capture()
    assert sim.camera.capture().rgb.shape == (64, 96, 3)
    sim = small_sim(faults=["camera_drop@p=0.25"], seed=3)
    drops = 0
    for _ in range(80):
        try:
            sim.camera.capture()
        except CameraError:
            drops += 1
    assert 8 <= drops <= 35


def test_a_slow_camera_frame_shows_and_is_posed_where_the_arm_was_and_a_stale_one_is_refused() -> None:
    sim = small_sim(faults=["slow_camera@n=2,lag=0.3", "slow_camera@n=3,lag=0.8"])
    m = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("detect")))
    sim.clock.advance(0.9)
    on_time = sim.camera.capture()  # first opportunity: on time
    assert on_time.stamp == pytest.approx(0.9)
    assert np.allclose(on_time.T_base_camera, sim.robot.fk(sim.arm.q, "camera_color_optical_frame"))
    sim.clock.advance(0.1)
    late = sim.camera.capture()
    assert late.stamp == pytest.approx(0.7)
    then = sim.arm.q_at(0.7)
    assert np.allclose(then, m.trajectory.sample(0.7)[0], atol=1e-4)  # the planned motion 0.2 s before the capture
    assert np.abs(then - sim.arm.q).max() > 1e-3  # the arm moved on since: the frame is not from where it is now
    assert np.allclose(late.extras["q"], then)
    assert np.allclose(late.T_base_camera, sim.robot.fk(then, "camera_color_optical_frame"))
    with pytest.raises(CameraError, match="stale frame"):  # 0.8 s > camera.max_age_s (0.5 s)
        sim.camera.capture()
    run_until_done(sim, m)


def test_a_pose_error_misplaces_a_frame_taken_on_the_move_only() -> None:
    sim = small_sim(faults=["pose_error@p=1.0,by=0.04"])
    at_rest = sim.camera.capture()
    assert np.allclose(at_rest.T_base_camera, sim.robot.fk(sim.arm.q, "camera_color_optical_frame"))
    m = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("detect")))
    sim.clock.advance(0.5)
    moving = sim.camera.capture()
    true = sim.robot.fk(moving.extras["q"], "camera_color_optical_frame")
    assert np.linalg.norm(moving.T_base_camera[:3, 3] - true[:3, 3]) == pytest.approx(0.04)
    assert np.allclose(moving.T_base_camera[:3, :3], true[:3, :3])
    assert [f.kind for f in sim.faults.fired] == ["pose_error"]
    run_until_done(sim, m)


def test_estop_halts_the_arm_and_refuses_commands() -> None:
    sim = small_sim(faults=["estop@t=0.6"])
    m = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("detect")))
    run_until_done(sim, m)
    assert m.status() == MotionStatus.ABORTED and m.error == "estop"
    assert sim.arm.health().estop and not sim.arm.health().ok
    assert sim.clock.now() == pytest.approx(0.6, abs=0.06)
    q = sim.arm.q.copy()
    sim.clock.advance(1.0)
    assert np.array_equal(sim.arm.q, q)
    with pytest.raises(HardwareError, match="e-stopped"):
        sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("fold")))
