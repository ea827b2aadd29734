"""Why the referee counted a collision: each contact of a mission replayed against the plan that made the motion.

Runs ``vineprune mission --seed S`` with thesis-level segmentation noise (as the mission benchmark does) and keeps
the last plan of every planning task. When the referee records a new contact, the configuration is examined in the
planner's world as it stands (the perceived scene and the allowances the plan was made with) and against the true
vine: how far the configuration lies from the plan's validated path (joint space; the timed trajectory may leave
it between waypoints), what the planner's checks say there, where the true wood inside the body lies (distance to
the blade centre, to the nearest perceived vine sphere), and which perceived spheres the body touches and why they
were let pass (near an allowed cut point, or sliding on or off a cut). Nothing changes the mission: the planner
and the referee are watched through ``planning.tasks.add_task_observer`` and ``SimWorld.add_collision_observer``.

    .venv/bin/python -m bench.diagnostics.collisions --seed 5
    .venv/bin/python -m bench.diagnostics.collisions --seed 5 --config FILE --sequential false
    .venv/bin/python -m bench.diagnostics.collisions --seed 20 --campaign --fault shears_jam@p=0.28   # a campaign's
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

import numpy as np

from core.frames import SHEARS_TCP
from mission.config import load_config
from mission.runner import MissionRunner
from mission.sim_mission import build_sim_mission
from planning.tasks import MotionPlanner, observing_tasks
from planning.types import PlanResult
from sim_hw.geometry import tube_surface_points
from sim_hw.world import CollisionEvent, SimWorld


def _path_deviation(path: np.ndarray | None, q: np.ndarray) -> float:
    """Max-joint distance (rad) from q to the nearest point of the piecewise-linear joint path."""
    if path is None or len(path) == 0:
        return float("nan")
    if len(path) == 1:
        return float(np.max(np.abs(path[0] - q)))
    a, b = path[:-1], path[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0.0, 1.0)
    return float(np.min(np.max(np.abs(a + t[:, None] * d - q), axis=1)))


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--config", default=None, help="a config file, as `vineprune mission --config` takes")
    ap.add_argument("--sequential", default="true", choices=("true", "false"),
                    help="false: the thesis' way (back to the detect pose after every cut), the benchmark's baseline")
    ap.add_argument("--fault", action="append", default=[], metavar="SPEC",
                    help="a fault to inject, as `vineprune mission --fault` takes (repeatable)")
    ap.add_argument("--campaign", action="store_true",
                    help="the fault campaign's small mission (bench.campaign.campaign_config) on top of --config")
    return ap.parse_args(argv)


def _wood(world: SimWorld, planner: MotionPlanner, ev: CollisionEvent, q: np.ndarray, Tb: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The true organ's surface points (1 mm apart, base_link) inside the colliding body at q: (the points, their
    depth inside the box, their coordinates in the body's frame, the body's pose, where its points lie inside), or
    None, said why, when the body is not a box."""
    oid = int(ev.obstacle.split(":")[1])
    o = world.vine.organs[oid]
    pts_w = tube_surface_points(o.points, o.radii, 0.001)
    body = next(b for b in planner.robot.collision_bodies if b.name == ev.body)
    k = [b.name for b in planner.robot.collision_bodies].index(ev.body)
    T = planner.robot.body_transforms(q)[k]
    pts_b = (Tb[:3, :3] @ pts_w.T).T + Tb[:3, 3]
    half = np.asarray(body.dims, float) / 2.0 if hasattr(body, "dims") else None
    if half is None or len(half) != 3:
        print(f"   body {ev.body} is not a box; {len(pts_b)} surface points of the organ")
        return None
    local = (pts_b - T[:3, 3]) @ T[:3, :3]
    inside = np.all(np.abs(local) <= half, axis=1)
    wood = pts_b[inside]
    print(f"   true wood inside {ev.body}: {len(wood)} points (1 mm sampling)")
    return wood, half, local, T, inside


def _spheres(planner: MotionPlanner, q: np.ndarray, wood: np.ndarray, T: np.ndarray, tcp_b: np.ndarray) -> None:
    """The perceived vine spheres near the true wood inside the body, and why the planner let them pass."""
    w = planner.world
    centers = w.vine_centers
    if not len(centers):
        return
    dc = np.linalg.norm(centers[None, :, :] - wood[:, None, :], axis=2)
    near = dc.min(axis=1)
    radii = w.vine_radii
    print(f"   nearest perceived vine sphere to that wood: {1000 * near.min():.1f} - {1000 * near.max():.1f} mm "
          f"(radii {1000 * radii.min():.1f} - {1000 * radii.max():.1f} mm); {len(centers)} spheres in the world")
    touching = np.flatnonzero(np.min(np.linalg.norm(centers[:, None, :] - wood[None, :, :], axis=2), axis=1)
                              <= radii + 0.004)
    for i in touching[:8]:
        c = centers[i]
        lc = (c - T[:3, 3]) @ T[:3, :3]
        da = np.min(np.linalg.norm(w.allowed_points - c, axis=1)) if len(w.allowed_points) else np.inf
        print(f"     sphere {i}: jaw frame {np.round(1000 * lc, 1).tolist()} mm, {1000 * np.linalg.norm(c - tcp_b):.1f}"
              f" mm from the blade centre, {1000 * da:.1f} mm from an allowed point, sliding "
              f"{i in w.sliding_off(q)}")


def _examine(runner: MissionRunner, last: dict, world: SimWorld, ev: CollisionEvent, q: np.ndarray, stamp: float,
             motion_id: int, Tb: np.ndarray) -> None:
    """One new referee contact against the last plan and the planner's world as it stands (module docstring)."""
    print(f"\n== collision at {stamp:.2f} s: {ev.body} on {ev.obstacle} (motion {motion_id})", flush=True)
    if not last:
        print("   no plan recorded yet")
        return
    planner, res = last["planner"], last["result"]
    path = res.path if res.path is not None else res.trajectory.q
    print(f"   last plan: {last['task']} ({res.planner}; target {last['target']}); its "
          f"{'path' if res.path is not None else 'trajectory'} has {len(path)} waypoints; q lies "
          f"{_path_deviation(path, q):.4f} rad (max joint) from it")
    if ev.depth_m is not None:
        print(f"   the referee: {1000 * ev.depth_m:.2f} mm deep, {ev.why}")
    w = planner.world
    before = w.allowed_points
    w.set_allowed(last["allowed"])  # the cuts the plan let the jaws touch near, as when it was planned
    try:
        _check(runner, planner, world, ev, q, Tb)
    finally:
        w.set_allowed(before if len(before) else None)


def _check(runner: MissionRunner, planner: MotionPlanner, world: SimWorld, ev: CollisionEvent, q: np.ndarray,
           Tb: np.ndarray) -> None:
    """The planner's checks at q, the true wood in the body and the perceived spheres near it (``_examine``)."""
    w = planner.world
    print(f"   planner checks at q: valid {w.is_valid(q)}; contacts {w.contacts(q)[:6]}; "
          f"allowed points {len(w.allowed_points)}; anchors {sorted(w.anchors)}")
    tcp_b = planner.robot.fk(q, SHEARS_TCP)[:3, 3]
    if len(w.allowed_points):
        print(f"   blade centre {np.round(tcp_b, 4).tolist()} (base), "
              f"{1000 * np.min(np.linalg.norm(w.allowed_points - tcp_b, axis=1)):.1f} mm from the nearest allowed point")
    if not ev.obstacle.startswith("organ:"):
        return
    found = _wood(world, planner, ev, q, Tb)
    if found is None:
        return
    wood, half, local, T, inside = found
    if not len(wood):
        return
    depth = np.min(half - np.abs(local[inside]), axis=1)
    dtcp = np.linalg.norm(wood - tcp_b, axis=1)
    print(f"   their distance to the blade centre {1000 * dtcp.min():.1f} - {1000 * dtcp.max():.1f} mm; deepest "
          f"{1000 * depth.max():.1f} mm inside the box; in the jaw frame (mm) "
          f"{np.round(1000 * local[inside][np.argmax(depth)], 1).tolist()}")
    _spheres(planner, q, wood, T, tcp_b)
    scene = runner.services.scene.points
    if len(scene):
        ds = np.min(np.linalg.norm(scene - wood[np.argmax(depth)], axis=1))
        print(f"   nearest scene point (any layer, before voxelling) to the deepest wood: {1000 * ds:.1f} mm")


def main(argv: list[str] | None = None) -> None:
    a = _parse(argv)
    cfg = load_config(a.config)
    if a.campaign:
        from bench.campaign import campaign_config

        cfg = campaign_config(cfg)
    cfg.sim.seed = a.seed
    cfg.mission.segmentation_noise = "thesis"
    cfg.mission.sequential_cuts = a.sequential == "true"
    runner, sim, log = build_sim_mission(cfg, faults=a.fault)
    last: dict = {}

    def planned(task: str, planner: MotionPlanner, call: Mapping[str, Any], res: PlanResult) -> None:
        """Keep the last successful plan of every planning task."""
        if res.ok:
            target = call["target"] if task in ("plan_to_cut", "plan_to_cut_sequential") else None
            allowed = res.info.get("engaged_points", res.info.get("cut_point", call.get("cut_point")))
            last.update(task=task, planner=planner, result=res, target=getattr(target, "designation", None), allowed=allowed)

    Tb = np.linalg.inv(sim.world.T_world_base)

    def collided(world: SimWorld, q: np.ndarray, stamp: float, motion_id: int, events: list[CollisionEvent]) -> None:
        for ev in events:
            _examine(runner, last, world, ev, q, stamp, motion_id, Tb)

    with observing_tasks(planned), sim.world.observing_collisions(collided):
        result = runner.run()
    log.close()
    print(f"\nmission {result.outcome}; collisions {len(sim.world.collisions)}")


if __name__ == "__main__":
    main()
