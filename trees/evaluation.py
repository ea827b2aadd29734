"""Scoring a mission on the fake against the simulated vine's expected pruning."""

from __future__ import annotations


def evaluate_mission(result, sim, cfg) -> dict:
    """What the shears really did to the simulated vine (from the referee). The comparison with the expert
    decisions comes with the rules issue."""
    closes = sim.world.cuts
    return {"organs_cut": sorted({c.organ for c in closes if c.outcome == "cut"})}
