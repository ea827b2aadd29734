"""Which expected cuts the shears can reach at all: collision-free cut poses on the true vine, per cut-pose grid.

For each procedural vine seed, every cut of the expert's primary plan (``sim_hw.expected_cuts.expected_regions``) is
given to the planner's pose search (``MotionPlanner.cut_poses``) in the planning world of the *true* vine's surface
(``sim_hw.planning_scene.planning_world``), from the detect pose, with the cut allowed to slide ``--slide`` m along
its organ. Each config file given (``--config``, repeatable; none: the defaults) is one column: whether its
``planning.tasks`` grid (``cut_yaw_deg``, ``cut_pitch_deg``, ``cut_roll_deg``, ``cut_pose_candidates``, ...) finds a
pose, and the first pose found. No perception and no mission: what the grid itself leaves out, not the scene's error
(``bench.diagnostics.blocked_cuts`` is the perceived side).

    .venv/bin/python -m bench.diagnostics.true_poses --seeds 1 2 3 4 5
    .venv/bin/python -m bench.diagnostics.true_poses --seeds 1 2 3 4 5 --config old_grid.yaml --config ""
"""

from __future__ import annotations

import argparse

import numpy as np

from core.cut import Cut
from mission.config import load_config
from planning.robot_model import RobotModel
from planning.tasks import MotionPlanner
from sim_hw.expected_cuts import expected_regions
from sim_hw.planning_scene import planning_world
from sim_hw.sim import build_sim


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", required=True, help="procedural vine seeds")
    ap.add_argument("--config", action="append", default=None,
                    help="a config file whose planning section is one column (repeatable; '' the defaults)")
    ap.add_argument("--slide", type=float, default=0.01, help="how far each cut may slide along its organ (m)")
    a = ap.parse_args(argv)
    names = a.config or [""]
    configs = [load_config(c or None) for c in names]
    robot = RobotModel(configs[0].robot)
    found = [0] * len(configs)
    cuts = 0
    for seed in a.seeds:
        cfg0 = configs[0].model_copy(deep=True)
        cfg0.sim.seed = seed
        sim = build_sim(cfg0.sim, cfg0.robot)
        q0 = robot.named("detect")
        for region in expected_regions(sim.vine, sim.world.T_world_base):
            for c in region.plans[0].cuts:
                cuts += 1
                target = Cut(c.point, c.axis, c.designation, window=(-a.slide, a.slide))
                row = [f"vine {seed} {c.designation} {c.role}:"]
                for k, cfg in enumerate(configs):
                    world = planning_world(sim.world, robot, cfg.planning.collision)
                    planner = MotionPlanner(robot, world, cfg.planning, rng=np.random.default_rng(0))
                    poses, _ = planner.cut_poses(q0, target, limit=1,
                                                 max_candidates=cfg.planning.tasks.cut_pose_candidates)
                    found[k] += bool(poses)
                    if poses:
                        p = poses[0]
                        row.append(f"[{names[k] or 'defaults'}] yaw {p.yaw_deg:+.0f} pitch {p.pitch_deg:+.0f} "
                                   f"roll {p.roll_deg:+.0f}{' flipped' if p.flipped else ''} "
                                   f"slide {1000 * p.slide_m:+.0f} mm")
                    else:
                        row.append(f"[{names[k] or 'defaults'}] no pose")
                print(" ".join(row))
    for k, name in enumerate(names):
        print(f"{name or 'defaults'}: {found[k]} of {cuts} cuts with a collision-free pose on the true vine")


if __name__ == "__main__":
    main()
