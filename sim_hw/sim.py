"""Assemble the simulated robot: world, clock and the fakes behind the ``hardware`` interfaces."""

from __future__ import annotations

from dataclasses import dataclass

from hardware.interfaces import Hardware
from planning.config import RobotConfig
from planning.robot_model import RobotModel
from sim_hw.clock import SimClock
from sim_hw.config import SimConfig
from sim_hw.fake_arm import FakeArm
from sim_hw.fake_camera import FakeCamera
from sim_hw.fake_shears import FakeShears
from sim_hw.faults import FaultPlan
from sim_hw.vine import TruthParams, Vine, VineError
from sim_hw.vine_yaml import load_vine
from sim_hw.world import SimWorld, check_clear_of_arm, check_clear_of_base


def truth_params(cfg: SimConfig) -> TruthParams:
    t = cfg.truth
    return TruthParams(t.alpha_dorsal_deg, t.alpha_ventral_deg, t.alpha_lateral_deg, t.alpha_cross_deg,
                       t.vigour_from_m, t.vigour_to_m)


@dataclass
class SimRobot:
    robot: RobotModel
    vine: Vine
    world: SimWorld
    clock: SimClock
    faults: FaultPlan
    arm: FakeArm
    shears: FakeShears
    camera: FakeCamera
    original_vine: Vine | None = None  # the vine as it stood before the mission cut it (kept by the mission's assembly)

    @property
    def hardware(self) -> Hardware:
        return Hardware(self.arm, self.shears, self.camera, self.clock, extras={"sim": self})

    def report(self) -> dict:
        """What the referee saw: cuts, the jaws' touches, collisions (contacts no close made touches count now),
        limit violations, injected faults."""
        self.world.settle()
        return {
            "cuts": [c.to_json() for c in self.world.cuts],
            "touches": [t.to_json() for t in self.world.touches],
            "touch_summary": self.world.touch_summary(),
            "collisions": [c.to_json() for c in self.world.collisions],
            "limit_violations": [v.to_json() for v in self.arm.violations],
            "faults_fired": [{"kind": f.kind, "stamp": round(f.stamp, 4), "spec": f.spec} for f in self.faults.fired],
        }


def build_sim(sim: SimConfig | None = None, robot_cfg: RobotConfig | None = None, vine: Vine | None = None,
              faults: list[str] | None = None, robot: RobotModel | None = None) -> SimRobot:
    """The kinematic fake with the configured (or given) vine; the arm starts folded. VineError when the vine does
    not stand clear of the robot's base (``sim_hw.world.check_clear_of_base``) or grows through the folded arm
    (``check_clear_of_arm``)."""
    sim = sim or SimConfig()
    robot = robot or RobotModel(robot_cfg)
    source = vine.name if vine is not None else sim.vine or f"procedural:{sim.seed}"
    vine = vine if vine is not None else load_vine(sim.vine, sim.seed, sim.procedural)
    world = SimWorld(vine, robot, sim.base, sim.shears.cut_tolerance_m, robot.config.shears.max_cut_diameter_mm,
                     touch=robot.config.shears.touch)
    try:
        check_clear_of_base(vine, world.T_world_base)
    except VineError as e:
        raise VineError(f"{source}: {e}") from None
    clock = SimClock(sim.arm.step_s, sim.realtime)
    plan = FaultPlan.parse(list(sim.faults) + list(faults or []), seed=sim.seed)
    arm = FakeArm(robot, world, clock, plan, sim.arm)
    try:
        check_clear_of_arm(world, arm.q)
    except VineError as e:
        raise VineError(f"{source}: {e}") from None
    shears = FakeShears(world, arm, clock, plan, robot.config.shears.actuation_s)
    camera = FakeCamera(world, arm, clock, sim.camera, sim.depth_noise, plan, seed=sim.seed)
    return SimRobot(robot, vine, world, clock, plan, arm, shears, camera)
