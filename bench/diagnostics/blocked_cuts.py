"""Why a mission's cuts found no collision-free pose: the perceived planning scene against the true vine.

Runs ``vineprune mission --seed S`` with thesis-level segmentation noise (as the mission benchmark does). Each time
a cut plan fails with no collision-free pose, the cut's candidate poses (the first ``--candidates`` reachable ones
at each point of its slide window) are solved for IK again, and every solution is checked in the perceived scene
(the planner's world at that moment) and against the true vine (the referee). Printed per blocked cut: how many
solutions the true vine leaves free, and of the perceived vine spheres that block those, how far they lie from the
true organs' surfaces and from the cut, which bodies they block and where in the tcp frame they lie. The extra IK
calls draw on the planner's random generator, so after the first blocked cut the mission can go differently from a
plain run. What else would free the cut:

- ``--depths``: each candidate also moved along its tool axis (the organ deeper in or nearer the tips of the jaws);
  how many of those solutions the perceived scene leaves free, and how many of those touch the true vine;
- ``--near-cut RADIUS EXPLAINED VOXEL PADDING``: a finer model near the cut, the scene points the plant model's
  surface explains replaced by that surface;
- ``--clearance``: where the cut lies on the true vine, and how close the true-free solutions' jaws come to the true
  wood beyond the 3 cm the referee allows them (negative: how deep they lie in it, which the referee's contact
  points miss).

The planner is watched through ``planning.tasks.add_task_observer``, for the run only.

    .venv/bin/python -m bench.diagnostics.blocked_cuts --seed 4
    .venv/bin/python -m bench.diagnostics.blocked_cuts --seed 6 --config FILE   # e.g. mission.fused_free_views: 0
    .venv/bin/python -m bench.diagnostics.blocked_cuts --seed 8 --clearance --depths 0 0.005 0.01 -0.004
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from core.cut import Cut
from core.frames import SHEARS_TCP
from mission.config import Config, load_config
from mission.runner import MissionRunner
from mission.sim_mission import build_sim_mission
from planning.collision import CollisionWorld
from planning.cut_poses import iter_cut_pose_candidates, translate_along_tool
from planning.shears_model import is_jaw
from planning.tasks import MotionPlanner, observing_tasks
from planning.types import PlanResult
from sim_hw.expected_cuts import nearest_organ
from sim_hw.geometry import closest_on_polyline, tangent_at, value_at
from sim_hw.planning_scene import organ_surface_points, planning_world, to_base
from sim_hw.sim import SimRobot


def _surface_distance(sim: SimRobot, p_base: np.ndarray) -> float:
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


def _where(sim: SimRobot, target: Cut) -> str:
    """Where the cut lies on the true vine: how far from the cordon's surface, and the angle between
    the cut's axis and the cordon's radial direction there (0: the organ leaves the cordon straight out)."""
    T = sim.world.T_world_base
    p = T[:3, :3] @ target.point + T[:3, 3]
    axis = T[:3, :3] @ target.axis
    cordon = next(o for o in sim.vine.organs.values() if o.kind == "cordon")
    s, d, c = closest_on_polyline(cordon.points, p)
    surf = d - value_at(cordon.points, cordon.radii, s)
    radial = (p - c) / max(d, 1e-9)
    tang = tangent_at(cordon.points, s)
    ang = float(np.degrees(np.arccos(min(1.0, abs(float(axis @ radial)) / max(float(np.linalg.norm(axis)), 1e-9)))))
    up = float(np.degrees(np.arcsin(np.clip(radial[2], -1.0, 1.0))))
    along = float(np.degrees(np.arccos(min(1.0, abs(float(axis @ tang)) / float(np.linalg.norm(axis))))))
    return (f"{surf * 1000:.0f} mm off the cordon's surface, {up:+.0f} deg round it from level, axis {ang:.0f} deg from "
            f"radial, {along:.0f} deg from the cordon's axis")


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--candidates", type=int, default=30, help="reachable candidates per slide point")
    ap.add_argument("--depths", type=float, nargs="+", default=[0.0],
                    help="offsets of each candidate along its tool axis to try too (m; positive: the organ deeper in the jaws)")
    ap.add_argument("--near-cut", type=float, nargs=4, default=None, metavar=("RADIUS", "EXPLAINED", "VOXEL", "PADDING"),
                    help="also count the solutions free in a world where, within RADIUS of the cut, the scene points within "
                    "EXPLAINED of the plant model's surface are replaced by it, all at VOXEL and PADDING (m)")
    ap.add_argument("--clearance", action="store_true",
                    help="print how close the jaws of the true-free solutions come to the true wood beyond the 30 mm allowance")
    ap.add_argument("--config", default=None, help="a config file, as `vineprune mission --config` takes")
    a = ap.parse_args(argv)
    a.depths = [0.0] + [d for d in a.depths if d != 0.0]  # the counts above are the solutions at the pose itself
    return a


@dataclass
class _Run:
    """What examining a blocked cut needs: the arguments, the config and the mission."""

    a: argparse.Namespace
    cfg: Config
    runner: MissionRunner
    sim: SimRobot


@dataclass
class _Tally:
    """What one blocked cut's IK solutions showed (the counts of ``_line``)."""

    sols: int = 0
    free: int = 0
    blockers: list[np.ndarray] = field(default_factory=list)
    local: list[np.ndarray] = field(default_factory=list)  # the blocking spheres in the candidate's tcp frame
    bodies: Counter = field(default_factory=Counter)
    true_bodies: Counter = field(default_factory=Counter)  # what the referee says blocks the others, "body on class"
    per_depth: Counter = field(default_factory=Counter)
    false_free: Counter = field(default_factory=Counter)  # perceived free, in contact on the true vine
    clearances: list[float] = field(default_factory=list)
    alt_free: int = 0
    alt_false: int = 0


def _model_near_cut(run: _Run, point: np.ndarray) -> CollisionWorld:
    """The ``--near-cut`` world: the scene with the points the plant model explains near the cut replaced by
    its surface, at a finer voxel."""
    a, cfg, sim = run.a, run.cfg, run.sim
    pts = run.runner.services.scene.points
    last = getattr(run.runner.services.rules, "last", None)  # the rules stage's last outcome (a RulesStage's)
    vol = np.asarray(last.volume_points if last is not None else np.zeros((0, 3)), float).reshape(-1, 3)
    near = np.linalg.norm(pts - point, axis=1) <= a.near_cut[0]
    if len(vol):
        d, _ = cKDTree(vol).query(pts[near])
        idx = np.flatnonzero(near)
        near[idx[d > a.near_cut[1]]] = False
    ccfg = cfg.planning.collision.model_copy(update={"voxel_m": a.near_cut[2], "vine_padding_m": a.near_cut[3]})
    w = planning_world(sim.world, sim.robot, ccfg, vine_points_world=np.zeros((0, 3)))
    vol_near = vol[np.linalg.norm(vol - point, axis=1) <= a.near_cut[0]]
    w.set_vine_points(np.vstack([pts[~near], vol_near]))
    return w


def _jaw_clearance(planner: MotionPlanner, q: np.ndarray, points: np.ndarray, beyond_m: float) -> float:
    """Signed clearance (m) of either jaw box to the points farther than ``beyond_m`` from the blade centre: the
    smallest distance, or, when some lie inside a jaw, minus how deep the deepest lies."""
    Ts = planner.robot.body_transforms(q)
    tcp = planner.robot.fk(q, SHEARS_TCP)[:3, 3]
    far = points[np.linalg.norm(points - tcp, axis=1) > beyond_m]
    best = np.inf
    for i, body in enumerate(planner.robot.collision_bodies):
        if not is_jaw(body.name) or not len(far):
            continue
        local = np.abs((far - Ts[i][:3, 3]) @ Ts[i][:3, :3]) - np.asarray(body.dims) / 2.0
        inside = np.all(local <= 0.0, axis=1)
        if inside.any():
            best = min(best, float(np.min(np.max(local[inside], axis=1))))
        else:
            best = min(best, float(np.min(np.linalg.norm(np.maximum(local, 0.0), axis=1))))
    return best


def _count_solution(run: _Run, planner: MotionPlanner, q: np.ndarray, T: np.ndarray, cand_T: np.ndarray, depth: float,
                    extra: list[np.ndarray], alt: CollisionWorld | None, truth: np.ndarray | None, t: _Tally) -> None:
    """One IK solution of a candidate moved ``depth`` along its tool axis (pose ``T``), checked in the perceived
    scene, against the true vine and in the ``--near-cut`` world; what blocks it in the perceived scene."""
    true_contacts = run.sim.world.contacts(q)
    if planner.world.is_valid(q):
        t.per_depth[depth] += 1
        t.false_free[depth] += bool(true_contacts)
    if depth != 0.0:
        return
    if alt is not None:
        alt.set_allowed(np.vstack([np.reshape(cand_T[:3, 3], (1, 3)), *extra]))
        if alt.is_valid(q):
            t.alt_free += 1
            t.alt_false += bool(true_contacts)
    t.sols += 1
    if true_contacts:
        T_wb = run.sim.world.T_world_base
        cut_organ, _, _ = nearest_organ(run.sim.vine, T_wb[:3, :3] @ cand_T[:3, 3] + T_wb[:3, 3])
        for body, obstacle in true_contacts:
            parts = obstacle.split(":")
            what = "the cut organ" if len(parts) == 3 and int(parts[1]) == cut_organ else parts[-1]
            t.true_bodies[f"{body} on {what}"] += 1
        return
    t.free += 1
    if truth is not None:
        t.clearances.append(_jaw_clearance(planner, q, truth, 0.03))
    centres = planner.world.vine_centers
    Tinv = np.linalg.inv(T)
    for body, n in planner.world.contacts(q):
        t.bodies[body] += 1
        if n.startswith("vine:"):
            c = centres[int(n.split(":")[1])]
            t.blockers.append(c)
            t.local.append(Tinv[:3, :3] @ c + Tinv[:3, 3])


def _tally(run: _Run, planner: MotionPlanner, q_start: np.ndarray, target: Cut, extra: list[np.ndarray]) -> _Tally:
    """The cut's candidate poses (the first ``--candidates`` reachable ones at each point of its slide window, as the
    planner searches them) solved for IK again, at each ``--depths`` offset, every solution counted."""
    a = run.a
    ik = planner.ctx.ik(SHEARS_TCP)
    truth = to_base(run.sim.world, organ_surface_points(run.sim.vine, spacing=0.001)) if a.clearance else None
    alt = _model_near_cut(run, target.point) if a.near_cut else None
    t = _Tally()
    try:
        for _, point in target.points(planner.cfg.tasks.cut_slide_m):
            # the jaws may touch the vine round this point and the cut they come from, as in the planner's search
            planner.world.set_allowed(np.vstack([np.reshape(np.asarray(point, float), (1, 3)), *extra]))
            tried = 0
            for cand in iter_cut_pose_candidates(point, target.axis, planner.into_row, planner.cfg.tasks):
                if tried >= a.candidates:
                    break
                if not planner.reachable(cand.T):
                    continue
                tried += 1
                for depth in a.depths:
                    T = translate_along_tool(cand.T, depth)
                    hit: list[np.ndarray] = []

                    def collect(q: np.ndarray, hit: list[np.ndarray] = hit) -> bool:
                        hit.append(q)
                        return False  # every solution, valid or not

                    ik.solve(T, q_start, rng=planner.ctx.rng, seeds=3, accept=collect)
                    for q in hit[:2]:
                        _count_solution(run, planner, q, T, cand.T, depth, extra, alt, truth, t)
    finally:
        planner.world.set_allowed(None)
    return t


def _line(run: _Run, target: Cut, t: _Tally) -> str:
    """The blocked cut's line (module docstring)."""
    a, sim = run.a, run.sim
    line = f"{target.designation}: {t.sols} IK solutions, {t.free} free on the true vine"
    if t.true_bodies:
        line += f" (the others blocked there by {dict(t.true_bodies.most_common(4))})"
    if a.clearance:
        line += " (" + _where(sim, target) + ")"
    if t.blockers:
        b = np.unique(np.round(np.asarray(t.blockers), 6), axis=0)
        surf = np.array([_surface_distance(sim, p) for p in b]) * 1000
        to_cut = np.linalg.norm(b - target.point, axis=1) * 1000
        T = sim.world.T_world_base
        near: Counter[str] = Counter()
        cut_organ, _, _ = nearest_organ(sim.vine, T[:3, :3] @ target.point + T[:3, 3])
        cut_parent = None if cut_organ is None else sim.vine.organs[cut_organ].parent
        for p in b:
            o, _, _ = nearest_organ(sim.vine, T[:3, :3] @ p + T[:3, 3])
            if o is None:
                near["none"] += 1
                continue
            near["the cut organ" if o == cut_organ else "its parent" if o == cut_parent else
                 "a child of it" if sim.vine.organs[o].parent == cut_organ else sim.vine.organs[o].kind] += 1
        line += f"; the blocking spheres' nearest true organs {dict(near.most_common())}"
        line += (f"; {len(b)} perceived spheres block those: {np.median(surf):.1f} mm off the true surfaces (median), "
                 f"{np.mean(surf >= 5.0):.0%} 5 mm or more, {np.percentile(to_cut, 10):.0f}-{np.percentile(to_cut, 90):.0f} mm "
                 "from the cut (10-90 %)")
    if t.local:
        z = np.asarray(t.local)[:, 2] * 1000
        line += (f"; blocking bodies {dict(t.bodies.most_common(4))}; sphere z in the tcp frame "
                 f"{np.percentile(z, 10):.0f} / {np.median(z):.0f} / {np.percentile(z, 90):.0f} mm (10 / 50 / 90 %)")
    line += "; perceived-free solutions by depth along the tool axis (mm): " + ", ".join(
        f"{1000 * d:+.0f}: {t.per_depth[d]} ({t.false_free[d]} in contact on the true vine)" for d in a.depths)
    if t.clearances:
        c = np.asarray(t.clearances) * 1000
        line += (f"; true-free solutions' jaw clearance to the true wood beyond 30 mm of the blade centre "
                 f"{np.min(c):.1f} / {np.median(c):.1f} / {np.max(c):.1f} mm (min / median / max; negative: the jaw "
                 "lies that deep in the wood, which the referee's contact points miss)")
    if a.near_cut:
        line += f"; --near-cut world: {t.alt_free} free ({t.alt_false} in contact on the true vine)"
    return line


def main(argv: list[str] | None = None) -> None:
    a = _parse(argv)
    cfg = load_config(a.config)
    cfg.sim.seed = a.seed
    cfg.mission.segmentation_noise = "thesis"
    runner, sim, log = build_sim_mission(cfg)
    run = _Run(a, cfg, runner, sim)
    done: set[str] = set()

    def blocked(task: str, planner: MotionPlanner, call: Mapping[str, Any], res: PlanResult) -> None:
        """A cut plan that found no collision-free pose: examined, once per cut."""
        if task not in ("plan_to_cut", "plan_to_cut_sequential"):
            return
        target = call["target"]
        if not res.ok and "collision-free pose" in res.message and target.designation not in done:
            done.add(target.designation)
            points = [call["current_point"]] if task == "plan_to_cut_sequential" else list(call["allowed_extra"] or [])
            extra = [np.asarray(p, float).reshape(-1, 3) for p in points]
            print(_line(run, target, _tally(run, planner, np.asarray(call["q_start"], float), target, extra)), flush=True)

    with observing_tasks(blocked):
        result = runner.run()
    log.close()
    print(f"mission {result.outcome}; blocked cuts examined: {len(done)}")


if __name__ == "__main__":
    main()
