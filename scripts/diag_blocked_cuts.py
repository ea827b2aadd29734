"""Why a mission's cuts found no collision-free pose: the perceived planning scene against the true vine.

Runs ``vineprune mission --seed S`` with thesis-level segmentation noise (as the mission benchmark does). Each time
a cut plan fails with no collision-free pose, the cut's candidate poses (the first ``--candidates`` reachable ones
at each point of its slide window) are solved for IK again, and every solution is checked in the perceived scene
(the planner's world at that moment) and against the true vine (the referee). Printed per blocked cut: how many
solutions the true vine leaves free, and of the perceived vine spheres that block those, how far they lie from the
true organs' surfaces and from the cut. The extra IK calls draw on the planner's random generator, so after the
first blocked cut the mission can go differently from a plain run.

    .venv/bin/python scripts/diag_blocked_cuts.py --seed 4
    .venv/bin/python scripts/diag_blocked_cuts.py --seed 6 --config FILE   # e.g. mission.fused_free_views: 0
"""

from __future__ import annotations

import argparse

import numpy as np

import planning.tasks as tasks
from planning.cut_poses import iter_cut_pose_candidates
from sim_hw.geometry import closest_on_polyline, value_at
from trees.config import load_config
from trees.sim_mission import build_sim_mission


def _surface_distance(sim, p_base: np.ndarray) -> float:
    """Distance (m) from a base_link point to the nearest true organ surface (negative: inside)."""
    T = sim.world.T_world_base
    p = T[:3, :3] @ p_base + T[:3, 3]
    best = np.inf
    for o in sim.vine.organs.values():
        if o.kind == "node":
            continue
        s, d, _ = closest_on_polyline(o.points, p)
        best = min(best, d - value_at(o.points, o.radii, s))
    return float(best)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--candidates", type=int, default=30, help="reachable candidates per slide point")
    ap.add_argument("--config", default=None, help="a config file, as `vineprune mission --config` takes")
    a = ap.parse_args()
    cfg = load_config(a.config)
    cfg.sim.seed = a.seed
    cfg.mission.segmentation_noise = "thesis"
    runner, sim, log = build_sim_mission(cfg)
    done: set[str] = set()

    def examine(planner, q_start: np.ndarray, target, extra: list[np.ndarray]) -> None:
        ik = planner.ctx.ik("shears_tcp")
        planner._allowed_extra = [np.asarray(p, float).reshape(-1, 3) for p in extra]
        sols = free = 0
        blockers: list[np.ndarray] = []
        try:
            for _, point in target.points(planner.cfg.tasks.cut_slide_m):
                planner._allow(point)
                tried = 0
                for cand in iter_cut_pose_candidates(point, target.axis, planner.into_row, planner.cfg.tasks):
                    if tried >= a.candidates:
                        break
                    if not planner._reachable(cand.T):
                        continue
                    tried += 1
                    hit: list[np.ndarray] = []
                    ik.solve(cand.T, q_start, rng=planner.ctx.rng, seeds=3, accept=lambda q, hit=hit: hit.append(q) is not None)
                    for q in hit[:2]:
                        sols += 1
                        if sim.world.contacts(q):
                            continue
                        free += 1
                        centres = planner.world._vine_centers
                        blockers += [centres[int(n.split(":")[1])] for _, n in planner.world.contacts(q) if n.startswith("vine:")]
        finally:
            planner._allowed_extra = []
            planner.world.set_allowed(None)
        line = f"{target.name}: {sols} IK solutions, {free} free on the true vine"
        if blockers:
            b = np.unique(np.round(np.asarray(blockers), 6), axis=0)
            surf = np.array([_surface_distance(sim, p) for p in b]) * 1000
            to_cut = np.linalg.norm(b - target.point, axis=1) * 1000
            line += (f"; {len(b)} perceived spheres block those: {np.median(surf):.1f} mm off the true surfaces (median), "
                     f"{np.mean(surf >= 5.0):.0%} 5 mm or more, {np.percentile(to_cut, 10):.0f}-{np.percentile(to_cut, 90):.0f} mm "
                     "from the cut (10-90 %)")
        print(line, flush=True)

    for name in ("plan_to_cut", "plan_to_cut_sequential"):
        original = getattr(tasks.MotionPlanner, name)

        def wrapped(self, q_start, *args, _original=original, _name=name, **kwargs):
            res = _original(self, q_start, *args, **kwargs)
            target = args[1] if _name == "plan_to_cut_sequential" else args[0]
            if not res.ok and "collision-free pose" in res.message and target.name not in done:
                done.add(target.name)
                extra = [args[0]] if _name == "plan_to_cut_sequential" else list(kwargs.get("allowed_extra") or [])
                examine(self, np.asarray(q_start, float), target, extra)
            return res

        setattr(tasks.MotionPlanner, name, wrapped)
    result = runner.run()
    log.close()
    print(f"mission {result.outcome}; blocked cuts examined: {len(done)}")


if __name__ == "__main__":
    main()
