"""The mission's score judges what the shears did (the referee's closes), names why a region is incomplete, and
takes a vine file's statements as the expert's."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from behaviours.record import CutRecord, MissionRecord, RegionRecord
from core.cut import Cut
from mission.config import Config
from mission.evaluation import evaluate_mission, incomplete_cause, shears_closes
from sim_hw.sim import build_sim
from sim_hw.vine import VineError
from sim_hw.world import CutEvent

TWO_REGIONS = Path(__file__).resolve().parents[2] / "examples" / "vines" / "two_regions.yaml"


def _region(*cuts: CutRecord, status: str = "done") -> RegionRecord:
    return RegionRecord(1, "spur", np.zeros(3), status=status, decision="spur_cut", cuts=list(cuts))


def _cut(designation: str, at, status: str = "executed", reason: str = "") -> CutRecord:
    cut = Cut(np.asarray(at, float), np.array([0.0, 0.0, 1.0]), designation, kind="spur_cut", organ_class="cane",
              closes_at=np.asarray(at, float))
    return CutRecord(cut, status=status, reason=reason)


def _sim(*closes: tuple[str, tuple[float, float, float]]):
    cuts = [CutEvent(1.0 + k, outcome, np.asarray(p, float)) for k, (outcome, p) in enumerate(closes)]
    return SimpleNamespace(world=SimpleNamespace(T_world_base=np.eye(4), cuts=cuts))


def test_a_glance_or_a_close_on_nothing_is_no_cut() -> None:
    rec = _region(_cut("1.1.1", (0.5, 0.0, 0.5)), _cut("1.1.2", (0.5, 0.0, 0.55)))
    sim = _sim(("cut", (0.5, 0.0, 0.5005)), ("glance", (0.5, 0.0, 0.551)))
    closes = shears_closes(rec, sim, set())
    assert closes["1.1.1"].outcome == "cut" and closes["1.1.2"].outcome == "glance"
    assert incomplete_cause(rec, object(), closes) == "1.1.2: the shears closed but glance"
    sim = _sim(("cut", (0.5, 0.0, 0.5)), ("cut", (0.5, 0.0, 0.55)))
    assert incomplete_cause(rec, object(), shears_closes(rec, sim, set())) is None
    far = _sim(("cut", (0.5, 0.0, 0.5)), ("cut", (0.5, 0.05, 0.55)))  # the second close lies 5 cm off its plan
    assert "no close of the shears" in incomplete_cause(rec, object(), shears_closes(rec, far, set()))


def test_every_incomplete_region_names_its_cause() -> None:
    assert incomplete_cause(None, None, {}) == "not detected"
    assert incomplete_cause(_region(status="skipped"), None, {}) == "no plan (skipped)"
    missed = _region(_cut("1.1.1", (0.5, 0.0, 0.5), status="missed",
                          reason="plan_failed:collision: no collision-free pose for cut 1.1.1"))
    assert incomplete_cause(missed, object(), {}) == (
        "1.1.1 missed: plan_failed:collision: no collision-free pose for cut 1.1.1")
    assert incomplete_cause(_region(status="skipped"), object(), {}) == "region skipped"
    assert incomplete_cause(_region(status="no_cut"), object(), {}) is None  # nothing to cut, nothing left undone


def test_a_vine_files_statement_overrides_the_derived_expectation_in_the_missions_score(tmp_path: Path) -> None:
    data = yaml.safe_load(TWO_REGIONS.read_text())
    cfg = Config()
    cfg.sim.vine = str(TWO_REGIONS)
    sim = build_sim(cfg.sim, cfg.robot)
    result = SimpleNamespace(record=MissionRecord(), rules=SimpleNamespace(plans={}))
    derived = evaluate_mission(result, sim, cfg)["expected_vs_mission"]
    assert derived and all(r["category"] == "incomplete_pruning" and r["cause"] == "not detected" for r in derived)
    region = next(r for r in derived if r["expected_decision"] != "no_cut")
    roots = sorted(o.id for o in sim.vine.region_roots())
    data["regions"] = [{"root": roots[region["expected_region"]], "decision": "no_cut"}]
    stated = tmp_path / "stated.yaml"
    stated.write_text(yaml.safe_dump(data))
    cfg.sim.vine = str(stated)
    rows = evaluate_mission(result, build_sim(cfg.sim, cfg.robot), cfg)["expected_vs_mission"]
    assert next(r for r in rows if r["expected_region"] == region["expected_region"])["expected_decision"] == "no_cut"
    data["regions"] = [{"root": 999, "decision": "no_cut"}]
    stated.write_text(yaml.safe_dump(data))
    from mission.sim_mission import build_sim_mission

    with pytest.raises(VineError, match=r"stated\.regions\[0\]\.root"):
        build_sim_mission(cfg)
