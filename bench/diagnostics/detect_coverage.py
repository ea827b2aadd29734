"""How much of each simulated vine the detect poses put in the planning scene.

For vines ``seed+1 .. seed+vines`` (the mission benchmark's), the arm is put at every detect pose of the mission
config (``trees.mission_tree.detect_poses``), a frame is captured and its depth goes into a ``PerceivedScene``'s
detect layer, as the mission does. Then every vertex of every true arm, spur and cane axis within ``--reach`` of
the base is measured against the layer's voxels: the share farther than 1.5 and 3 cm is what a sampling path could
run into unseen. ``--tilts`` replaces ``mission.detect_tilts_rad``.

    .venv/bin/python -m bench.diagnostics.detect_coverage --vines 10 --seed 0
    .venv/bin/python -m bench.diagnostics.detect_coverage --vines 10 --seed 0 --tilts 0.6 --tilts-straight-ahead-only
"""

from __future__ import annotations

import argparse
from typing import cast

import numpy as np
from scipy.spatial import cKDTree

from mission.config import Config
from perception.regions import frame_points
from planning.collision import CollisionWorld
from planning.scene import PerceivedScene
from sim_hw.sim import build_sim
from trees.mission_tree import detect_poses


def _no_world() -> CollisionWorld:
    """The static world of a scene that only voxelises points: none (never asked for)."""
    return cast(CollisionWorld, None)


def coverage(seed: int, tilts: tuple[float, ...] | None, straight_ahead_only: bool, reach_m: float) -> np.ndarray:
    """Distances (m) from the true axis vertices within ``reach_m`` of the base to the nearest detect voxel."""
    cfg = Config()
    cfg.sim.seed = seed
    if tilts is not None:
        cfg.mission.detect_tilts_rad = tilts
    sim = build_sim(cfg.sim, cfg.robot)
    poses = detect_poses(cfg.mission)
    if straight_ahead_only:  # the tilted poses at yaw 0 only (the mission before 2026-12-18's fourth session)
        poses = [(off, t) for off, t in poses if t == 0.0 or off == 0.0]
    Tb = np.linalg.inv(sim.world.T_world_base)
    scene = PerceivedScene(_no_world, cfg.planning.collision.voxel_m, min_z=float(Tb[2, 3]) + 0.1,
                           max_range_m=cfg.planning.collision.local_radius_m)
    for off, tilt in poses:
        q = sim.robot.named("detect").copy()
        q[0] += off
        q[5] += tilt
        sim.arm.q = q
        scene.add_points(frame_points(sim.camera.capture()), "detect")
    tree = cKDTree(scene.layer_points("detect"))
    out = []
    for o in sim.vine.organs.values():
        if o.kind not in ("arm", "spur", "cane"):
            continue
        p = o.points @ Tb[:3, :3].T + Tb[:3, 3]
        p = p[np.linalg.norm(p, axis=1) < reach_m]
        if len(p):
            out.append(tree.query(p)[0])
    return np.concatenate(out) if out else np.zeros(0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vines", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tilts", type=float, nargs="*", default=None, help="mission.detect_tilts_rad (rad)")
    ap.add_argument("--tilts-straight-ahead-only", action="store_true", help="tilted poses at yaw 0 only")
    ap.add_argument("--reach", type=float, default=0.9, help="axis vertices within this of the base (m)")
    a = ap.parse_args(argv)
    tilts = tuple(a.tilts) if a.tilts is not None else None
    every = []
    for k in range(a.vines):
        d = coverage(a.seed + k + 1, tilts, a.tilts_straight_ahead_only, a.reach)
        every.append(d)
        print(f"vine {a.seed + k + 1}: {len(d)} axis points, > 1.5 cm {np.mean(d > 0.015):.3f}, > 3 cm {np.mean(d > 0.03):.3f}")
    d = np.concatenate(every)
    print(f"all: {len(d)} axis points, > 1.5 cm {np.mean(d > 0.015):.3f}, > 3 cm {np.mean(d > 0.03):.3f}")


if __name__ == "__main__":
    main()
