"""What the planning scene makes of each scan's obstacle points, against the true vine: the raw points, without
what ``mission.fused_free_views`` drops, and the obstacle points the scene gets (``planning.scan_surface``: by default
the TSDF surface the views agree on).

Runs ``vineprune mission --seed S`` with thesis-level segmentation noise. At every region's fusion, the scan's
obstacle points (the fused cloud and every surface the accepted views saw) are voxelised as the planning scene does
(``collision.voxel_m``, ``min_points['fused']``) three times: with every point, without the points the filter drops,
and as ``scan_surface`` returned them; each voxel's centroid is measured against the true organs' surfaces: on the
wood (< 2 mm) or off it (>= 5 mm). The scene's points themselves are measured too: the share within 1.5 mm of the
wood's surface and the 95th percentile of their distance to it.

The scan's points, its views and what the scene got are taken where the mission's ``FuseScan`` calls ``scan_surface``,
through its observer point (``planning.surface.observing_scan_surface``).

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
from planning.scene import PerceivedScene, seen_past
from planning.surface import observing_scan_surface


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
    m = cfg.mission
    totals = np.zeros(6, int)  # on / off voxels: every point, without the dropped ones, what the scene got
    tree, radii = _surface(sim)

    def off_wood(points: np.ndarray) -> np.ndarray:
        """Each point's distance outside the nearest true organ's surface (m; negative: inside)."""
        d, i = tree.query(points)
        return d - radii[i]

    def voxels(points: np.ndarray) -> tuple[int, int]:
        scene = PerceivedScene(_no_world, voxel, min_points={"fused": min_points})
        scene.add_points(points, "fused")
        off = off_wood(scene.layer_points("fused"))
        return int(np.sum(off < 0.002)), int(np.sum(off >= 0.005))

    def measured(points: np.ndarray, views, depth_range: tuple[float, float], out: np.ndarray) -> None:
        counts = seen_past(points, views, depth_range[0], depth_range[1], m.fused_free_margin_m, observed=False)
        kept = points[counts < m.fused_free_views] if m.fused_free_views else points
        row = np.array([*voxels(points), *voxels(kept), *voxels(out)])
        totals[:] += row
        near = np.abs(off_wood(out)) if len(out) else np.zeros(1)
        print(f"scan at {sim.clock.now():.1f} s: {len(points)} points, {len(points) - len(kept)} dropped; voxels on the "
              f"wood {row[0]} -> {row[2]} -> {row[4]}, 5 mm or more off it {row[1]} -> {row[3]} -> {row[5]}; the scene's "
              f"{len(out)} points: {np.mean(near <= 0.0015):.3f} within 1.5 mm of the wood, "
              f"p95 {1000 * np.percentile(near, 95):.1f} mm", flush=True)

    with observing_scan_surface(measured):
        result = runner.run()
    log.close()
    print(f"mission {result.outcome}; all scans: voxels on the wood {totals[0]} -> {totals[2]} -> {totals[4]}, "
          f"5 mm or more off it {totals[1]} -> {totals[3]} -> {totals[5]} (every point -> without the dropped ones -> "
          f"the scene's, {cfg.planning.scan_surface.method})")


if __name__ == "__main__":
    main()
