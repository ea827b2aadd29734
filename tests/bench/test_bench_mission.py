"""The mission benchmark's figures from the missions' summaries (the missions themselves replaced by canned ones)."""

from __future__ import annotations

import pytest

import bench.mission as bm


def _summary(robot_s: float, regions: list[dict], seq: bool) -> dict:
    return {"outcome": "completed", "regions_detected": len(regions), "robot_time_s": robot_s if seq else 2 * robot_s,
            "compute_time_s": 1.0, "regions": regions, "cuts_executed": 2, "collisions": 0, "limit_violations": 0,
            "categories": {"correct_cut": 1}, "correct_rate": 1.0, "scored_regions": 1, "correct_regions": 1,
            "referee": {"collisions": []}}


def test_the_bench_counts_the_regions_that_had_a_second_look_or_a_follow_up(monkeypatch: pytest.MonkeyPatch) -> None:
    plain = {"second_look": "", "follow_up": ""}
    looked = {"second_look": "second look made: base_bud_cut with 1 cuts before, spur_cut with 2 after", "follow_up": ""}
    both = {"second_look": "second look made: spur_cut with 1 cuts before, spur_cut with 2 after", "follow_up": "moved"}
    canned = [[plain, looked], [both, plain, plain]]

    def fake_map(job, jobs, workers):
        return [_summary(10.0 + k, canned[k // 2], seq) for k, (_, seq) in enumerate(jobs)]

    monkeypatch.setattr(bm, "map_jobs", fake_map)
    out = bm.bench_mission(vines=2, seed=0)
    assert (out["second_looks"], out["follow_ups"]) == (2, 1)
    assert out["completed"] == 2 and out["robot_time_per_vine_s_median"] == pytest.approx(11.0)
