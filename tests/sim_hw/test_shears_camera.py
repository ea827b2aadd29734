from __future__ import annotations

import numpy as np
import pytest

from hardware.interfaces import HardwareError, MotionStatus, ShearsState
from planning.robot_model import RobotModel
from sim_hw.config import BaseConfig
from tests.simtools import Q_WORK, run_until_done, small_sim, tcp_world, vine_through


def _close(sim):
    a = sim.shears.close()
    assert sim.shears.state() == ShearsState.CLOSING
    run_until_done(sim, a)
    return a


def _sim_with(vine_kwargs: dict, base: BaseConfig | None = None):
    base = base or BaseConfig()
    T = tcp_world(RobotModel(), Q_WORK, base)
    return small_sim(vine_through(T, **vine_kwargs), base=base, q0=Q_WORK), T


def test_close_on_a_cane_cuts_it_and_removes_what_is_above() -> None:
    sim, _ = _sim_with({})
    cane = sim.vine.organs[2]
    nodes_before = [n.id for n in sim.vine.nodes_of(2)]
    t0 = sim.clock.now()
    a = _close(sim)
    assert sim.clock.now() - t0 == pytest.approx(0.4, abs=0.06)
    ev = a.cut
    assert a.status() == MotionStatus.SUCCEEDED and ev.outcome == "cut" and ev.organ == 2
    kept = [n.id for n in sim.vine.nodes_of(2)]
    assert set(ev.removed) == set(nodes_before) - set(kept) and ev.removed
    assert all(sim.vine.organs[k].parent_s < ev.s for k in kept)
    assert cane.length == pytest.approx(ev.s, abs=1e-9)
    with pytest.raises(HardwareError, match="can only close from open"):
        sim.shears.close()
    run_until_done(sim, sim.shears.open())
    assert sim.shears.state() == ShearsState.OPEN


def test_close_on_nothing_is_recorded() -> None:
    sim = small_sim(q0=np.array([0.0, 0.0, 0.0, 0.5, 0.0, 0.5, 0.0]))
    a = _close(sim)
    assert a.cut.outcome == "nothing" and sim.world.cuts[-1].outcome == "nothing"


def test_close_along_the_cane_glances_off() -> None:
    sim, _ = _sim_with({"axis": "x"})
    assert _close(sim).cut.outcome == "glance"
    assert 2 in sim.vine.organs and len(sim.vine.nodes_of(2)) == 3


def test_too_thick_organ_faults_the_shears() -> None:
    sim, _ = _sim_with({"radius_mm": 15.0})
    a = _close(sim)
    assert a.status() == MotionStatus.ABORTED and a.cut.outcome == "too_thick"
    assert sim.shears.fault() == "too_thick"


def test_close_on_the_trellis_wire_is_recorded_as_such() -> None:
    robot = RobotModel()
    base = BaseConfig()
    T = tcp_world(robot, Q_WORK, base)
    base = BaseConfig(xyz_m=(base.xyz_m[0], base.xyz_m[1] - T[1, 3], base.xyz_m[2]))  # tcp at y = 0
    T = tcp_world(robot, Q_WORK, base)
    vine = vine_through(T, wire_height=float(T[2, 3]))
    vine.organs[2].points = vine.organs[2].points + np.array([0.0, 0.0, 0.2])  # the cane is elsewhere
    sim = small_sim(vine, base=base, q0=Q_WORK)
    assert _close(sim).cut.outcome == "wire"


def test_camera_frame_carries_pose_stamp_and_truth() -> None:
    sim = small_sim()
    sim.clock.advance(0.25)
    f = sim.camera.capture()
    assert f.stamp == pytest.approx(0.25)
    assert np.allclose(f.T_base_camera, sim.robot.fk(sim.arm.q, "camera_color_optical_frame"))
    assert f.depth_m.dtype == np.float32 and f.extras["class_ids"].shape == (64, 96)
    assert f.intrinsics.width == 96


def test_camera_depth_outside_its_range_is_no_depth_noise_included() -> None:
    # The D405 (and the ROS camera adapter reading one) reports no depth outside its range; the fake's noise must
    # not push a return past the far end (the same mission in process and over ROS sees the same pixels).
    from sim_hw.config import CameraConfig, DepthNoiseConfig, SimConfig
    from sim_hw.sim import build_sim

    def depths(max_range_m: float) -> tuple[np.ndarray, np.ndarray]:
        cfg = SimConfig(seed=0, camera=CameraConfig(width=96, height=64, max_range_m=max_range_m),
                        depth_noise=DepthNoiseConfig(sigma_at_half_m=0.05))  # 10 % at 0.5 m: many cross the end
        f = build_sim(cfg).camera.capture()
        return f.depth_m, f.extras["depth_true_m"]

    wide, true = depths(10.0)
    far = float(np.percentile(true[true > 0], 50))  # half of the returns lie beyond this
    d, _ = depths(far)
    assert np.any((wide > far) & (true > 0) & (true <= far))  # the noise pushes returns within the range past it
    assert not np.any((d > far) | ((d > 0) & (d < CameraConfig().min_range_m)))
    assert np.count_nonzero(d) > 0.2 * np.count_nonzero(true)
