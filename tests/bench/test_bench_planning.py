"""``bench planning`` passes over a vine the fake refuses at its base (wood through the folded arm) and says so,
instead of stopping there."""

from __future__ import annotations

import bench.planning
from sim_hw.vine import VineError


def test_a_refused_vine_is_skipped_and_listed(monkeypatch) -> None:
    real = bench.planning.build_sim

    def refuse_the_first(sim_cfg=None, *args, **kwargs):
        if sim_cfg is not None and sim_cfg.seed == 1:
            raise VineError("procedural:1: organ 3 (cane).points: passes 15 mm from the arm")
        return real(sim_cfg, *args, **kwargs)

    monkeypatch.setattr(bench.planning, "build_sim", refuse_the_first)
    res = bench.planning.bench_planning(cases=2, seed=0, execute=False)
    assert res["vines_refused"] == [1] and res["cases"] == 2
