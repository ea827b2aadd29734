from __future__ import annotations

from pathlib import Path

from rerun.chunk import RrdReader
from typer.testing import CliRunner

from cli.main import app
from mission.recorder import open_stream
from mission.sim_mission import build_sim_mission
from tests.mission_helpers import simple_rules, small_config

EXPECTED = {"/tree", "/tree/log", "/world/robot/links", "/world/camera", "/world/camera/rgb", "/world/camera/depth",
            "/world/camera/segmentation", "/world/fused/by_class", "/world/fused/by_instance", "/world/cuts",
            "/world/plan", "/world/regions", "/truth/vine"}


def _entities(path: Path) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for chunk in RrdReader(path).stream():
        out.setdefault(chunk.entity_path, set()).update(chunk.timeline_names)
    return out


def test_a_recorded_mission_holds_the_tree_clouds_cuts_and_trajectories(tmp_path: Path) -> None:
    rrd = tmp_path / "m.rrd"
    stream = open_stream(f"save:{rrd}")
    runner, sim, log = build_sim_mission(small_config(), rules=simple_rules, recorder_stream=stream)
    result = runner.run()
    stream.flush()
    stream.disconnect()
    assert result.outcome == "completed"
    ents = _entities(rrd)
    assert set(ents) >= EXPECTED, EXPECTED - set(ents)
    assert {"tick", "robot_time"} <= ents["/tree"]
    assert "robot_time" in ents["/world/robot/links"]


def test_replay_rebuilds_the_recording_from_the_report(tmp_path: Path) -> None:
    runner, sim, log = build_sim_mission(small_config(), rules=simple_rules, report_dir=tmp_path / "rep", media=True)
    runner.run()
    log.close()
    r = CliRunner().invoke(app, ["replay", str(tmp_path / "rep"), "--rerun", f"save:{tmp_path / 'replay.rrd'}"])
    assert r.exit_code == 0, r.output
    ents = _entities(tmp_path / "replay.rrd")
    assert set(ents) >= EXPECTED, EXPECTED - set(ents)


def test_replay_without_media_still_has_the_tree_and_scene(tmp_path: Path) -> None:
    runner, sim, log = build_sim_mission(small_config(), rules=simple_rules, report_dir=tmp_path / "rep")
    runner.run()
    log.close()
    r = CliRunner().invoke(app, ["replay", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
    ents = _entities(tmp_path / "rep" / "replay.rrd")
    assert {"/tree", "/world/robot/links", "/world/cuts", "/world/plan", "/world/camera"} <= set(ents)
    assert "/world/camera/rgb" not in ents  # frames are kept only with --report-media
    bad = CliRunner().invoke(app, ["replay", str(tmp_path)])
    assert bad.exit_code == 2 and "events.jsonl" in bad.output


def test_cuts_placed_again_after_a_follow_up_scan_replace_the_decisions_in_the_scene(tmp_path: Path) -> None:
    from mission.recorder import RerunRecorder

    rrd = tmp_path / "f.rrd"
    stream = open_stream(f"save:{rrd}")
    rec = RerunRecorder(stream)
    cut = {"designation": "1.2.1", "kind": "spur_cut", "point_m": [0.4, 0.0, 0.6], "axis": [0.0, 0.0, 1.0]}
    rec({"kind": "follow_up", "robot_time": 3.0, "decision": "spur_cut", "what": "cane 7: extended", "cuts": [cut]})
    stream.flush()
    stream.disconnect()
    ents = _entities(rrd)
    assert {"/world/cuts", "/tree/log"} <= set(ents)
