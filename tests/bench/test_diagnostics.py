"""The diagnosis scripts (``bench/diagnostics``) run end to end on the smallest inputs their arguments allow, and
the observer points they watch the code through: registered, an observer sees every call; taken out, none; and
nothing it is shown changes (benchmark figures are compared to the bit)."""

from __future__ import annotations

import importlib
import json
import re
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml

import behaviours.actions.fuse_scan as fuse_scan
import perception.rules as rules
import planning.scene
import planning.surface
import planning.tasks as tasks
from perception.rules import add_vigour_observer, measure_vigour, observing_vigour, remove_vigour_observer
from perception.rules_config import RulesConfig
from planning.tasks import add_task_observer, observing_tasks, remove_task_observer
from planning.timing import ptp_trajectory
from tests.perception.test_rules_nodes import vertical_cane_seen_from
from tests.planning_fixtures import example_sim, planner_for, target_on
from tests.simtools import run_until_done, small_sim

# A quick mission and quick scans: 424x240 frames, one region a side, one detect pose; the sampling planner's
# wall-clock cap out of reach (its iterations bound it), so that a slow machine plans the same paths.
SMALL: dict[str, Any] = {"sim": {"camera": {"width": 424, "height": 240}, "procedural": {"regions_per_side": [1, 1]}},
         "mission": {"detect_yaw_offsets_rad": [0.0], "detect_tilts_rad": []},
         "planning": {"planners": {"sampling_time_s": 30.0}}}


def _config(tmp_path: Path, **planning: dict) -> str:
    """A config file of ``SMALL`` with these ``planning`` sections' keys (as in ``config/default.yaml``) on top."""
    cfg = {**SMALL, "planning": {k: dict(v) for k, v in SMALL["planning"].items()}}
    for section, values in planning.items():
        cfg["planning"].setdefault(section, {}).update(values)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


def _records(tmp_path: Path, *rows: dict) -> str:
    """A per-region file as ``vineprune eval rules --records`` writes it (the fields the diagnostics read)."""
    path = tmp_path / "records.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return str(path)


def _run(capsys: pytest.CaptureFixture[str], name: str, argv: list[str]) -> str:
    """What ``python -m bench.diagnostics.NAME ARGV`` prints; it returns normally (exit status 0) and leaves no
    observer registered and nothing replaced."""
    module = importlib.import_module(f"bench.diagnostics.{name}")
    assert module.main(argv) is None
    assert not tasks._task_observers and not rules._vigour_observers and not planning.scene._seen_past_observers
    assert not planning.surface._observers
    assert fuse_scan.scan_surface is planning.surface.scan_surface
    return capsys.readouterr().out


# ---------------------------------------------------------------------------------------------- the diagnostics
def test_detect_coverage(capsys: pytest.CaptureFixture[str]) -> None:
    out = _run(capsys, "detect_coverage", ["--vines", "1", "--seed", "0", "--reach", "0.7"])
    assert re.search(r"^vine 1: [1-9]\d* axis points, > 1\.5 cm 0\.\d{3}, > 3 cm 0\.\d{3}$", out, re.M), out
    assert re.search(r"^all: [1-9]\d* axis points, > 1\.5 cm 0\.\d{3}, > 3 cm 0\.\d{3}$", out, re.M), out


def test_rules_margins(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    records = _records(tmp_path, {"vine": 0, "region": 0, "category": "incorrect_case"},
                       {"vine": 0, "region": 1, "category": "correct_cut"})
    out = _run(capsys, "rules_margins", ["--vines", "1", "--config", _config(tmp_path), "--records", records,
                                         "--vigour-mm", "5", "--angle-deg", "45"])
    assert re.search(r"^seed 0, 1 vines, [1-9]\d* regions; within reach of a threshold \(vigour 5\.0 mm, .*\): [1-9]", out,
                     re.M), out
    assert re.search(r"^  0:\d (incorrect_case|correct_cut) +(vigour|vertical)", out, re.M), out
    assert re.search(r"^records: 2 regions, 1 not correct, of which \d near a threshold", out, re.M), out


def test_rules_regions(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    records = _records(tmp_path, {"vine": 0, "region": 0, "category": "incorrect_case"})
    out = _run(capsys, "rules_regions", ["--noise", "perfect", "--config", _config(tmp_path), "--records", records])
    assert re.search(r"^=== vine 0 region 0: \w+ \(expected \w+, planned \w+\)$", out, re.M), out
    assert re.search(r"^  expert: \w+ — \w+ root ", out, re.M), out
    assert re.search(r"^      span: ", out, re.M), out
    assert re.search(r"^  perceived: (no plan|\w+ \(row \d+\) — )", out, re.M), out
    assert re.search(r"^      (check|expert's basal cane): ", out, re.M), out


def test_emergence(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = _run(capsys, "emergence", ["--vines", "1", "--noise", "perfect", "--config", _config(tmp_path), "--worst", "1"])
    found = re.search(r"^([1-9]\d*) canes on spurs or arms matched to true canes, \d+ spans between neighbours$", out, re.M)
    assert found, out
    assert re.search(r"^cue +canes +emerge MAE", out, re.M), out
    for cue in ("axis", "mean", "used", "w1.00 win5mm"):
        assert re.search(rf"^{re.escape(cue)} +{found[1]} +\d+\.\d\d ", out, re.M), (cue, out)
    assert re.search(r"^worst emergences by the cue in use:\n  vine 0 region \d+ cane \d+ \(true \d+ on \d+\): truth ", out,
                     re.M), out


def test_vigour(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = _run(capsys, "vigour", ["--vines", "1", "--workers", "1", "--percentiles", "50,65", "--config", _config(tmp_path)])
    assert re.search(r"^seed 0, perfect, 1 vines: [1-9]\d* regions whose basal cane was measured on the expected one$", out,
                     re.M), out
    for setting in ("percentile 50.0, taper over 20 mm", "percentile 65.0, taper over 20 mm", "percentile 65.0, no taper"):
        assert re.search(rf"^  {setting} +: MAE \d+\.\d{{3}} mm, median .* band side changed: ", out, re.M), (setting, out)


def test_mission_regions(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = _run(capsys, "mission_regions", ["--vines", "1", "--seed", "1", "--config", _config(tmp_path)])
    assert re.search(r"^seed 2 region 0: \w+ \(plan \w+; expected \w+, decided \w+\)", out, re.M), out
    assert re.search(r"^    1\.1\.1 (executed|missed) ", out, re.M), out
    assert re.search(r"^categories: \{'\w+': 1\}$", out, re.M), out
    assert re.search(r"^incomplete by cause: \{", out, re.M), out


def test_scan_filter(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = _run(capsys, "scan_filter", ["--seed", "2", "--config", _config(tmp_path)])
    scans = re.findall(r"^scan at \d+\.\d s: (\d+) points, (\d+) dropped; voxels on the wood (\d+) -> (\d+) -> (\d+), 5 mm or "
                       r"more off it (\d+) -> (\d+) -> (\d+); the scene's \d+ points: (0\.\d{3}|1\.000) within 1\.5 mm of the "
                       r"wood, p95 \d+\.\d mm$", out, re.M)
    assert scans and all(int(n) > int(dropped) > 0 for n, dropped, *_ in scans), out
    total = np.sum(np.array([row[2:8] for row in scans], int), axis=0)
    assert (f"; all scans: voxels on the wood {total[0]} -> {total[1]} -> {total[2]}, 5 mm or more off it {total[3]} -> "
            f"{total[4]} -> {total[5]} (every point -> without the dropped ones -> the scene's, tsdf)" in out), out


def test_collisions(capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The planner's jaws blind to the vine: on seed 2 a cut has other wood within a jaw's reach, the jaws go into it
    # on the way to the cut, and the referee says so. (Coarse collision checks collide or not by chance, and the
    # chance moves with the machine's floating point.)
    from planning.collision import CollisionWorld

    monkeypatch.setattr(CollisionWorld, "_jaw_contacts", lambda *args, **kwargs: False)
    out = _run(capsys, "collisions", ["--seed", "2", "--config", _config(tmp_path)])
    n = len(re.findall(r"^== collision at \d+\.\d\d s: \w+ on \S+ \(motion \d+\)$", out, re.M))
    assert n >= 1 and re.search(rf"^mission \w+; collisions {n}$", out, re.M), out
    assert re.search(r"^   last plan: plan_to_cut(_sequential)? \(.*; target 1\.1\.\d\); its trajectory has \d+ waypoints; q lies "
                     r"\d\.\d{4} rad", out, re.M), out
    assert re.search(r"^   planner checks at q: valid (True|False); contacts \[.*; anchors \[", out, re.M), out
    assert re.search(r"^   true wood inside shears_(?:blade|hook)_\d: [1-9]\d* points", out, re.M), out
    assert re.search(r"^   nearest perceived vine sphere to that wood: ", out, re.M), out
    assert re.search(r"^     sphere \d+: jaw frame \[.* sliding (True|False)$", out, re.M), out
    assert re.search(r"^   nearest scene point \(any layer, before voxelling\) to the deepest wood: ", out, re.M), out


def test_blocked_cuts(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # A perceived vine 2 cm fatter than it is: no collision-free pose for the cut; 10 candidates, no slide.
    config = _config(tmp_path, collision={"vine_padding_m": 0.02}, tasks={"cut_pose_candidates": 10, "cut_slide_m": []})
    out = _run(capsys, "blocked_cuts", ["--seed", "3", "--candidates", "1", "--clearance", "--depths", "0", "0.005",
                                        "--near-cut", "0.05", "0.01", "0.006", "0.002", "--config", config])
    line = re.search(r"^1\.1\.1: [1-9]\d* IK solutions, \d+ free on the true vine \(\d+ mm off the cordon's surface.*$", out, re.M)
    assert line, out
    for part in (r"; \d+ perceived spheres block those: ", r"; blocking bodies \{'shears_", r"by depth along the tool axis "
                 r"\(mm\): \+0: \d+ \(\d+ in contact on the true vine\), \+5: ", r"; true-free solutions' jaw clearance ",
                 r"; --near-cut world: \d+ free"):
        assert re.search(part, line[0]), (part, line[0])
    assert re.search(r"^mission \w+; blocked cuts examined: 1$", out, re.M), out


# ---------------------------------------------------------------------------------------------- the observer points
def _same_plan(a, b) -> bool:
    """Whether two plan results are the same to the bit (outcome, message, trajectory)."""
    if (a.ok, a.reason, a.message, a.planner) != (b.ok, b.reason, b.message, b.planner):
        return False
    if a.trajectory is None or b.trajectory is None:
        return a.trajectory is b.trajectory
    return all(np.array_equal(getattr(a.trajectory, k), getattr(b.trajectory, k)) for k in ("t", "q", "qd", "qdd"))


def test_true_poses(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    one_pose = tmp_path / "one_pose.yaml"  # a grid of the nominal pose alone, checked once: fewer cuts fit
    one_pose.write_text(yaml.safe_dump({"planning": {"tasks": {"cut_yaw_deg": [0.0], "cut_pitch_deg": [0.0],
                                                               "cut_roll_deg": [0.0], "cut_pose_candidates": 1}}}))
    out = _run(capsys, "true_poses", ["--seeds", "3", "--config", str(one_pose), "--config", ""])
    rows = re.findall(r"^vine 3 1\.\d+\.\d \w+: \[.+\] (?:yaw|no pose).*$", out, re.M)
    totals = dict(re.findall(r"^(\S+): (\d+) of \d+ cuts with a collision-free pose on the true vine$", out, re.M))
    assert rows and set(totals) == {str(one_pose), "defaults"}, out
    assert int(totals[str(one_pose)]) < int(totals["defaults"]) <= len(rows), out


def test_task_observers_see_every_task_and_change_nothing() -> None:
    sim = example_sim()
    q0 = sim.robot.named("detect")
    first, second = target_on(sim, 3, 0.12, "1.1.1"), target_on(sim, 2, 0.055, "1.1.2")

    def plans() -> list:
        """Each task once, on a fresh planner (the same random stream every time)."""
        mp = planner_for(sim)
        cut = mp.plan_to_cut(q0, first)
        assert cut.trajectory is not None, cut.message
        q_cut = cut.trajectory.q[-1]
        return [cut, mp.plan_to_cut_sequential(q_cut, first.point, second), mp.plan_retreat(q_cut, cut_point=first.point),
                mp.plan_back(q_cut, "detect", cut_point=first.point), mp.plan_to_scan(q0, second.point)]

    plain = plans()
    assert all(r.ok for r in plain), [r.message for r in plain]
    seen: list[tuple] = []
    with observing_tasks(lambda *call: seen.append(call)):
        watched = plans()
    assert all(_same_plan(a, b) for a, b in zip(plain, watched, strict=True))
    assert [s[0] for s in seen] == ["plan_to_cut", "plan_to_cut_sequential", "plan_retreat", "plan_back", "plan_to_scan"]
    assert sorted(tasks.TASKS) == sorted(s[0] for s in seen)
    assert all(s[3] is r for s, r in zip(seen, watched, strict=True))  # the very result the caller gets
    planner = seen[0][1]
    assert isinstance(planner, tasks.MotionPlanner) and all(s[1] is planner for s in seen)
    cut_call, seq_call = seen[0][2], seen[1][2]
    assert cut_call["target"] is first and cut_call["q_start"] is q0 and cut_call["allowed_extra"] is None
    assert cut_call["skip_poses"] == 0 and cut_call["sampling"] is False and "self" not in cut_call
    assert seq_call["current_point"] is first.point and seq_call["target"] is second
    assert seen[3][2] == {"q_start": seen[3][2]["q_start"], "named": "detect", "cut_point": first.point, "goal": None}
    # taken out, an observer sees nothing more; add/remove as the context manager does
    calls: list[str] = []

    def note(task, planner, call, result) -> None:  # noqa: ANN001 (the observer's signature)
        calls.append(task)

    add_task_observer(note)
    try:
        planner_for(sim).plan_back(q0, "fold")
    finally:
        remove_task_observer(note)
    planner_for(sim).plan_back(q0, "fold")
    assert calls == ["plan_back"] and len(seen) == 5 and not tasks._task_observers
    with pytest.raises(ValueError):
        remove_task_observer(note)


def test_collision_observers_see_the_events_each_check_records_and_change_nothing() -> None:
    def collide(sim) -> list[dict]:  # noqa: ANN001
        run_until_done(sim, sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("home"))))
        return [e.to_json() for e in sim.world.collisions]

    plain = collide(small_sim())
    assert any(e["obstacle"].startswith("organ:") for e in plain), plain
    sim = small_sim()
    seen: list[tuple] = []
    with sim.world.observing_collisions(lambda *call: seen.append(call)):
        watched = collide(sim)
    assert watched == plain
    assert [e.to_json() for s in seen for e in s[4]] == plain  # every event recorded, once, in order
    assert all(s[0] is sim.world and s[4] and all(e.stamp == s[2] for e in s[4]) and len(s[1]) == 7 for s in seen)
    # taken out: a check still records, the observer is not called
    calls: list[int] = []

    def note(world, q, stamp, motion_id, events) -> None:  # noqa: ANN001
        calls.append(motion_id)

    sim.world.add_collision_observer(note)
    assert sim.world.check_collisions(sim.arm.q, 99.0, 1000) and calls == [1000]
    assert sim.world.check_collisions(sim.arm.q, 99.0, 1000) == [] and calls == [1000]  # nothing new: not called
    sim.world.remove_collision_observer(note)
    assert sim.world.check_collisions(sim.arm.q, 99.5, 1001) and calls == [1000]
    with pytest.raises(ValueError):
        sim.world.remove_collision_observer(note)


def test_vigour_observers_see_every_mask_width_read_and_change_nothing() -> None:
    r = 0.0045
    cane, views = vertical_cane_seen_from(0.46, 0.60, (0.52, 0.50), r)
    cane.points = cane.axis + np.array([-r, 0.0, 0.0])  # a few points: measured on the masks, not on its profile
    graph = SimpleNamespace(up=np.array([0.0, 0.0, 1.0]), row=np.array([0.0, 1.0, 0.0]))
    cfg = RulesConfig()
    plain = measure_vigour(cane, graph, cfg, views)  # type: ignore[arg-type]  # the baseline reads up and row only
    assert plain[2] == "mask_width" and plain[0] is not None and plain[0] == pytest.approx(2000 * r, abs=0.4)
    seen: list[tuple] = []
    with observing_vigour(lambda *call: seen.append(call)):
        watched = measure_vigour(cane, graph, cfg, views)  # type: ignore[arg-type]
    assert watched == plain and len(seen) == 1
    assert seen[0][0] is cane and seen[0][1] is views and seen[0][2] is cfg.vigour
    assert seen[0][3][0] == pytest.approx(plain[0] / 1000.0) and seen[0][3][1] is None
    calls: list[float] = []

    def note(c, v, vcfg, read) -> None:  # noqa: ANN001
        calls.append(read[0])

    add_vigour_observer(note)
    measure_vigour(cane, graph, cfg, views)  # type: ignore[arg-type]
    remove_vigour_observer(note)
    measure_vigour(cane, graph, cfg, views)  # type: ignore[arg-type]
    assert len(calls) == 1 and len(seen) == 1 and not rules._vigour_observers
    with pytest.raises(ValueError):
        remove_vigour_observer(note)
