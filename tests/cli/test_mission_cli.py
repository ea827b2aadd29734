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
    r = runner.invoke(app, ["mission", "--seed", "1", "--fault", "estop@t=3", "--report", str(tmp_path), "--no-live",
                            "--config", str(_small_config(tmp_path))])
    assert r.exit_code == 1 and "e-stop" in r.output
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["outcome"] == "aborted" and s["collisions"] == 0


def _small_config(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text("sim:\n  camera: {width: 424, height: 240}\n  procedural: {regions_per_side: [2, 3]}\n"
                 "mission:\n  detect_yaw_offsets_rad: [0.0]\n  detect_tilts_rad: []\n")
    return p
