from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app
from mission.report import read_events

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("fmt", ["ascii", "unicode", "dot", "svg", "png"])
def test_tree_renders_in_every_format(tmp_path: Path, fmt: str) -> None:
    r = runner.invoke(app, ["tree", "--format", fmt, "--out", str(tmp_path / "t")])
    assert r.exit_code == 0, r.output
    if fmt in ("ascii", "unicode"):
        assert "SafeStop" in r.output and "ForEachRegion" in r.output
    else:
        out = tmp_path / f"t.{fmt}"
        assert out.is_file() and out.stat().st_size > 500
        if fmt == "png":
            assert out.read_bytes()[:4] == b"\x89PNG"


def test_killed_mission_keeps_every_event_up_to_the_kill(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("vineprune")
    report = tmp_path / "rep"
    p = subprocess.Popen([str(exe), "mission", "--seed", "1", "--report", str(report), "--no-live"], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    log = report / "events.jsonl"
    while time.time() < deadline:
        if log.is_file() and len(log.read_text().splitlines()) >= 12:
            break
        time.sleep(0.2)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    events = read_events(report)
    assert len(events) >= 12
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    assert events[0]["kind"] == "mission_start"
    assert not (report / "summary.json").exists() or json.loads((report / "summary.json").read_text())


def test_mission_cli_reports_an_estop_with_exit_1(tmp_path: Path) -> None:
    r = runner.invoke(app, ["mission", "--seed", "1", "--fault", "estop@t=3", "--report", str(tmp_path / "rep"),
                            "--no-live", "--config", str(_small_config(tmp_path))])
    assert r.exit_code == 1 and "e-stop" in r.output
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert s["outcome"] == "aborted" and s["collisions"] == 0


def _small_config(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text("sim:\n  camera: {width: 424, height: 240}\n  procedural: {regions_per_side: [2, 3]}\n"
                 "mission:\n  detect_yaw_offsets_rad: [0.0]\n  detect_tilts_rad: []\n")
    return p


def test_shears_that_always_jam_exit_with_the_misses_code(tmp_path: Path) -> None:
    r = runner.invoke(app, ["mission", "--seed", "1", "--fault", "shears_jam@p=1.0", "--no-live",
                            "--config", str(_small_config(tmp_path))])
    assert r.exit_code == 3, r.output
    assert "mission completed_with_misses" in r.output and "cuts missed" in r.output and "shears_jammed" in r.output


def test_sigterm_stops_safely_and_writes_the_summary(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("vineprune")
    report = tmp_path / "rep"
    p = subprocess.Popen([str(exe), "mission", "--seed", "1", "--report", str(report), "--no-live",
                          "--config", str(_small_config(tmp_path))], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 180
    log = report / "events.jsonl"
    while time.time() < deadline and p.poll() is None:  # SIGTERM once the arm is on its way to the first region
        if log.is_file() and '"kind": "motion_start"' in log.read_text():
            break
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 1, err
    assert "mission stopped: stopped by SIGTERM" in err and "Traceback" not in err
    s = json.loads((report / "summary.json").read_text())
    assert s["outcome"] == "stopped" and s["reason"] == "stopped by SIGTERM"
    assert s["final_state"]["arm_at_rest"] and s["final_state"]["shears"] == "open" and s["collisions"] == 0
    events = read_events(report)
    assert [e["kind"] for e in events[-2:]] == ["final_state", "mission_end"]
