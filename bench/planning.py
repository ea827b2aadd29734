"""``vineprune bench planning``: plan_to_cut on ground-truth targets of procedural vines."""

from __future__ import annotations

import statistics
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from core.cut import Cut
from planning.config import PlanningConfig, RobotConfig
from planning.robot_model import RobotModel
from planning.tasks import MotionPlanner
from planning.timing import SlowZone, toppra_optimal_duration
from planning.types import FailureReason
from planning.validate import validate_trajectory
from sim_hw.config import BaseConfig, SimConfig
from sim_hw.geometry import point_at, tangent_at
from sim_hw.planning_scene import planning_world, to_base
from sim_hw.procedural import generate_vine
from sim_hw.sim import build_sim, truth_params
from sim_hw.vine import Vine, VineError


@dataclass
class BenchTarget:
    kind: str  # cane / spur_arm
    organ: int
    s: float
    world_point: np.ndarray
    world_axis: np.ndarray


def truth_targets(vine: Vine, sim: SimConfig) -> list[BenchTarget]:
    """Cuts the rules would ask for, from the true geometry: on each basal cane between its 2nd and 3rd
    node (the first cut of a spur cut) and on the region's spur or arm just above the basal cane (the
    second cut, close to the cordon)."""
    out: list[BenchTarget] = []
    for r in vine.region_truth(truth_params(sim)):
        if r.basal_cane is None:
            continue
        cane = vine.organs[r.basal_cane]
        nodes = vine.nodes_of(cane.id)
        if len(nodes) >= 3:
            s = (nodes[1].parent_s + nodes[2].parent_s) / 2
        else:
            s = min(cane.length * 0.5, (nodes[-1].parent_s + 0.02) if nodes else 0.05)
        out.append(BenchTarget("cane", cane.id, s, point_at(cane.points, s), tangent_at(cane.points, s)))
        parent = vine.organs[cane.parent] if cane.parent is not None else None
        if parent is not None and parent.kind in ("spur", "arm"):
            above = [c.parent_s for c in vine.children(parent.id) if c.kind != "node" and c.parent_s > cane.parent_s]
            s_next = min(above) if above else parent.length
            s2 = (cane.parent_s + s_next) / 2
            out.append(BenchTarget("spur_arm", parent.id, s2, point_at(parent.points, s2),
                                   tangent_at(parent.points, s2)))
    return out


def bench_planning(cases: int = 200, seed: int = 0, execute: bool = True, robot_cfg: RobotConfig | None = None,
                   planning_cfg: PlanningConfig | None = None) -> dict:
    rng = np.random.default_rng(seed)
    robot = RobotModel(robot_cfg)
    pcfg = planning_cfg or PlanningConfig()
    per_kind = {"cane": cases - cases // 2, "spur_arm": cases // 2}
    picked: list[tuple[int, float, BenchTarget]] = []
    refused: list[int] = []  # vines the fake refuses at their base (wood through or against the folded arm)
    vine_seed = seed * 1000
    while any(v > 0 for v in per_kind.values()):
        vine_seed += 1
        sim_cfg = SimConfig(seed=vine_seed)
        vine = generate_vine(sim_cfg.procedural, vine_seed)
        base_d = float(rng.uniform(0.35, 0.5))
        try:
            build_sim(SimConfig(seed=vine_seed, base=BaseConfig(xyz_m=(0.0, -base_d, 0.5))), vine=vine, robot=robot)
        except VineError:
            refused.append(vine_seed)
            continue
        for t in truth_targets(vine, sim_cfg):
            if per_kind[t.kind] > 0:
                per_kind[t.kind] -= 1
                picked.append((vine_seed, base_d, t))
    rows: list[dict[str, Any]] = []
    worlds: dict[tuple[int, float], tuple] = {}
    q_detect = robot.named("detect")
    # the fine check: half the planner's own validator spacing, so it can catch what the planner's check missed
    fine_res = pcfg.planners.validate_resolution_rad / 2
    for vine_seed, base_d, t in picked:
        key = (vine_seed, base_d)
        if key not in worlds:
            sim_cfg = SimConfig(seed=vine_seed, base=BaseConfig(xyz_m=(0.0, -base_d, 0.5)))
            sim = build_sim(sim_cfg, robot=robot)
            worlds = {key: (sim, planning_world(sim.world, robot, pcfg.collision))}
        sim, cw = worlds[key]
        Tb = np.linalg.inv(sim.world.T_world_base)
        target = Cut(to_base(sim.world, t.world_point[None])[0], Tb[:3, :3] @ t.world_axis, f"{t.kind}:{t.organ}")
        planner = MotionPlanner(robot, cw, pcfg, rng=np.random.default_rng(len(rows)))
        # Does the target have a collision-free IK solution at all? (a wider search than the planner's)
        cw.set_allowed([target.point])
        free, _ = planner.cut_poses(q_detect, target, limit=1, max_candidates=400)
        cw.set_allowed(None)
        t0 = time.perf_counter()
        res = planner.plan_to_cut(q_detect, target)
        ms = (time.perf_counter() - t0) * 1000.0
        row: dict[str, Any] = {"kind": t.kind, "free_ik": bool(free), "ok": res.ok, "ms": ms, "planner": res.planner,
                               "reason": None if res.ok else cast(FailureReason, res.reason).value}
        if res.ok:
            assert res.trajectory is not None  # plan_to_cut succeeds with a timed trajectory
            touch = robot.config.shears.touch
            zone = None if touch.strict else SlowZone(np.asarray(res.info["cut_point"])[None, :], touch.engage_radius_m,
                                                      touch.engage_speed_m_s)
            opt = toppra_optimal_duration(robot, res.info["path"], zone)
            row["ratio"] = res.trajectory.duration / opt
            cw.set_allowed([res.info.get("cut_point", target.point)])  # where the blades close (a cut may slide)
            cw.exempt_end(res.trajectory.q[-1])  # the jaws sliding onto the cut, as the planner validated them
            fine = validate_trajectory(robot, res.trajectory, q_detect, cw, resolution_rad=fine_res)
            cw.exempt_end(None)
            cw.set_allowed(None)
            row["collision"] = not fine.ok
            if execute:
                n_before = len(sim.world.collisions)
                sim.arm.q = q_detect.copy()
                m = sim.arm.execute(res.trajectory)
                while not m.status().done:
                    sim.clock.advance(0.1)
                sim.world.reached(sim.arm.q)  # the jaws' touches on the way in are judged against the cut reached
                row["fake_collisions"] = len(sim.world.collisions) - n_before
                row["fake_violations"] = len(sim.arm.violations)
                sim.arm.violations.clear()
        rows.append(row)

    def rate(sel: list[dict]) -> float | None:
        eligible = [r for r in sel if r["free_ik"]]
        return round(sum(r["ok"] for r in eligible) / len(eligible), 4) if eligible else None

    plan_ms = [r["ms"] for r in rows]
    ratios = [r["ratio"] for r in rows if "ratio" in r]
    return {
        "bench": "planning",
        "cases": len(rows),
        "targets_with_free_ik": sum(r["free_ik"] for r in rows),
        "success_rate": rate(rows),
        "spur_arm_success_rate": rate([r for r in rows if r["kind"] == "spur_arm"]),
        "cane_success_rate": rate([r for r in rows if r["kind"] == "cane"]),
        "success_rate_all_targets": round(sum(r["ok"] for r in rows) / len(rows), 4),
        "plan_ms_median": round(statistics.median(plan_ms), 1),
        "plan_ms_p95": round(float(np.percentile(plan_ms, 95)), 1),
        "duration_over_optimal_median": round(statistics.median(ratios), 4) if ratios else None,
        "planner_mix": dict(Counter(r["planner"] for r in rows if r["ok"])),
        "failure_reasons": dict(Counter(r["reason"] for r in rows if not r["ok"] and r["free_ik"])),
        "collisions": sum(r.get("collision", False) for r in rows),
        "fine_check_resolution_rad": fine_res,
        "fake_collisions": sum(r.get("fake_collisions", 0) for r in rows),
        "fake_limit_violations": sum(r.get("fake_violations", 0) for r in rows),
        "vines_refused": refused,
        "seed": seed,
        "targets": {"success_rate": 0.95, "spur_arm_success_rate": 0.90, "plan_ms_median": 150, "plan_ms_p95": 1000,
                    "duration_over_optimal_median": 1.10, "collisions": 0},
    }
