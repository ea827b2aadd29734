"""What ``mission.fused_free_views`` takes out of the planning scene: each scan's obstacle points against the true vine.

Runs ``vineprune mission --seed S`` with thesis-level segmentation noise. At every region's fusion, the scan's
obstacle points (the fused cloud and every surface the accepted views saw) are voxelised as the planning scene does
(``collision.voxel_m``, ``min_points['fused']``) twice, with every point and without the points the filter drops,
and each voxel's centroid is measured against the true organs' surfaces: on the wood (< 2 mm) or off it (>= 5 mm).

The scan's points and the filter's counts are taken where the mission's ``FuseScan`` calls ``seen_past``, through its
observer point (``planning.scene.observing_seen_past``).

    .venv/bin/python -m bench.diagnostics.scan_filter --seed 6
"""

from __future__ import annotations

import argparse
from typing import cast

import numpy as np
from scipy.spatial import cKDTree

from mission.config import load_config
from mission.sim_mission import build_sim_mission
from planning.collision import CollisionWorld
from planning.scene import PerceivedScene, observing_seen_past


def _surface(sim) -> tuple[cKDTree, np.ndarray]:
    """The true organs' axes every mm (base_link) and their radius there."""
    Tb = np.linalg.inv(sim.world.T_world_base)
    pts, radii = [], []
    for o in sim.vine.organs.values():
        if o.kind == "node" or len(o.points) < 2:
            continue
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(o.points, axis=0), axis=1))]
        ss = np.arange(0.0, s[-1], 0.001)
        p = np.column_stack([np.interp(ss, s, o.points[:, k]) for k in range(3)])
        pts.append(p @ Tb[:3, :3].T + Tb[:3, 3])
        radii.append(np.interp(ss, s, o.radii))
    return cKDTree(np.vstack(pts)), np.concatenate(radii)


def _no_world() -> CollisionWorld:
    """The static world of a scene that only voxelises points: none (never asked for)."""
    return cast(CollisionWorld, None)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--config", default=None, help="a config file, as `vineprune mission --config` takes")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    cfg.sim.seed = a.seed
    cfg.mission.segmentation_noise = "thesis"
    runner, sim, log = build_sim_mission(cfg)
    voxel, min_points = cfg.planning.collision.voxel_m, runner.services.scene.min_points["fused"]
    totals = np.zeros(4, int)  # on / off voxels with every point, on / off without the dropped ones

    def voxels(points: np.ndarray, tree: cKDTree, radii: np.ndarray) -> tuple[int, int]:
        scene = PerceivedScene(_no_world, voxel, min_points={"fused": min_points})
        scene.add_points(points, "fused")
        d, i = tree.query(scene.layer_points("fused"))
        off = d - radii[i]
        return int(np.sum(off < 0.002)), int(np.sum(off >= 0.005))

    def measured(points: np.ndarray, counts: np.ndarray) -> None:
        tree, radii = _surface(sim)
        kept = np.asarray(points)[counts < cfg.mission.fused_free_views]
        row = np.array([*voxels(np.asarray(points), tree, radii), *voxels(kept, tree, radii)])
        totals[:] += row
        print(f"scan at {sim.clock.now():.1f} s: {len(points)} points, {len(points) - len(kept)} dropped; voxels on the wood "
              f"{row[0]} -> {row[2]}, 5 mm or more off it {row[1]} -> {row[3]}", flush=True)

    with observing_seen_past(measured):
        result = runner.run()
    log.close()
    print(f"mission {result.outcome}; all scans: voxels on the wood {totals[0]} -> {totals[2]}, "
          f"5 mm or more off it {totals[1]} -> {totals[3]}")


if __name__ == "__main__":
    main()
