"""Issue 34: bad input gets one clear line naming the field or the value, exit code 2, and nothing moves."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

import mission.ros_mission
import mission.sim_mission
from cli.main import app
from mission.config import ConfigError, load_config
from mission.report import EventLog, ReportDirError

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "vines" / "two_regions.yaml"
ROBOT_YAML = ROOT / "config" / "robot.yaml"


def assert_refused(r, *names: str) -> str:
    """Exit 2, one ``error:`` line on stderr that holds every name, no traceback; returns the line."""
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for name in names:
        assert name in lines[0], (name, lines[0])
    assert "Traceback" not in r.output
    return lines[0]


@pytest.fixture
def nothing_moves(monkeypatch):
    """Counts the missions built and the motions commanded to the fake arm (both must stay 0)."""
    from sim_hw.fake_arm import FakeArm

    calls = {"built": 0, "motions": 0}
    build = mission.sim_mission.build_sim_mission

    def counting_build(*a, **k):
        calls["built"] += 1
        return build(*a, **k)

    def no_motion(self, trajectory):
        calls["motions"] += 1
        raise AssertionError("a motion was commanded")

    monkeypatch.setattr(mission.sim_mission, "build_sim_mission", counting_build)
    monkeypatch.setattr(FakeArm, "execute", no_motion)
    return calls


# ---------------------------------------------------------------------------------------------- the files the CLI reads
def _bad_file(tmp_path: Path, kind: str) -> tuple[Path, str]:
    """A bad YAML file of ``kind`` and a piece of the message that says what is wrong with it."""
    p = tmp_path / f"{kind}.yaml"
    if kind == "binary":
        p.write_bytes(bytes(range(256)) * 4)
        return p, "binary"
    if kind == "not_utf8":
        p.write_bytes("caf\u00e9: 1\n".encode("latin-1"))
        return p, "not UTF-8"
    if kind == "list":
        p.write_text("- a\n- b\n")
        return p, "mapping"
    if kind == "scalar":
        p.write_text("just a string\n")
        return p, "mapping"
    if kind == "bad_yaml":
        p.write_text("sim: [1, 2\n")
        return p, "not valid YAML"
    if kind == "control_char":
        p.write_text("sim: \x07\n")
        return p, "not valid YAML"
    if kind == "directory":
        p.mkdir()
        return p, "directory"
    assert kind == "missing"
    return p, "does not exist"


FILE_KINDS = ["binary", "not_utf8", "list", "scalar", "bad_yaml", "control_char", "directory", "missing"]


@pytest.mark.parametrize("kind", FILE_KINDS)
@pytest.mark.parametrize("command", ["config check", "mission --config", "ros run --config", "sim vine --vine",
                                     "mission --vine"])
def test_a_bad_file_is_named_in_one_line(tmp_path: Path, kind: str, command: str, nothing_moves) -> None:
    path, what = _bad_file(tmp_path, kind)
    args = {"config check": ["config", "check", str(path)],
            "mission --config": ["mission", "--no-live", "--config", str(path)],
            "ros run --config": ["ros", "run", "--config", str(path)],
            "sim vine --vine": ["sim", "vine", "--vine", str(path)],
            "mission --vine": ["mission", "--no-live", "--vine", str(path), "--report", str(tmp_path / "rep")]}[command]
    assert_refused(runner.invoke(app, args), str(path), what)
    assert nothing_moves["motions"] == 0
    if command == "mission --config":
        assert nothing_moves["built"] == 0
    if command == "mission --vine":
        assert not (tmp_path / "rep" / "events.jsonl").exists()


def test_an_empty_vine_file_is_refused_and_an_empty_config_is_the_defaults(tmp_path: Path) -> None:
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert_refused(runner.invoke(app, ["sim", "vine", "--vine", str(empty)]), str(empty), "holds nothing")
    assert runner.invoke(app, ["config", "check", str(empty)]).exit_code == 0


@pytest.mark.parametrize("command", ["config", "vine", "robot"])
def test_an_unreadable_file_is_named_in_one_line(tmp_path: Path, monkeypatch, command: str) -> None:
    path = tmp_path / "locked.yaml"
    path.write_text("sim: {}\n")
    read_bytes = Path.read_bytes

    def refuse(self: Path) -> bytes:
        if self == path:
            raise PermissionError(13, "Permission denied")
        return read_bytes(self)

    monkeypatch.setattr(Path, "read_bytes", refuse)  # root reads a chmod 000 file: refuse it here
    args = {"config": ["config", "check", str(path)], "vine": ["sim", "vine", "--vine", str(path)],
            "robot": ["ros", "run", "--config", str(path)]}[command]
    assert_refused(runner.invoke(app, args), str(path), "cannot read", "Permission denied")


def test_the_console_script_prints_no_traceback_for_a_binary_config(tmp_path: Path) -> None:
    path, _ = _bad_file(tmp_path, "binary")
    exe = Path(sys.executable).with_name("vineprune")
    out = subprocess.run([str(exe), "config", "check", str(path)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [f"error: {path}: a binary file, expected a config file (YAML text)"]


# ---------------------------------------------------------------------------------------------- sim.faults, named poses
def test_a_bad_fault_in_the_config_is_refused_by_every_command(tmp_path: Path, nothing_moves) -> None:
    cfg = tmp_path / "faults.yaml"
    cfg.write_text('sim:\n  faults: ["shears_jam@p=0.2", "shears_jam@q=1"]\n')
    with pytest.raises(ConfigError, match=r"sim\.faults\[1\]: fault 'shears_jam@q=1'"):
        load_config(cfg)
    assert_refused(runner.invoke(app, ["config", "check", str(cfg)]), "sim.faults[1]", "'q'")
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--config", str(cfg)]), "sim.faults[1]")
    assert_refused(runner.invoke(app, ["tree", "--config", str(cfg)]), "sim.faults[1]")
    cfg.write_text('sim:\n  faults: ["explode@p=0.5"]\n')
    assert_refused(runner.invoke(app, ["config", "check", str(cfg)]), "sim.faults[0]", "unknown kind 'explode'")
    assert nothing_moves == {"built": 0, "motions": 0}


@pytest.mark.parametrize(("pose", "joint", "q"), [
    ("fold", "joint_2", [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ("detect", "joint_6", [0.0, 0.0, 0.0, 0.0, 0.0, -2.5, 0.0]),
    ("home", "joint_1", [7.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
])
def test_a_named_pose_outside_the_joint_limits_is_refused(tmp_path: Path, pose: str, joint: str, q: list[float],
                                                          nothing_moves) -> None:
    cfg = tmp_path / "pose.yaml"
    cfg.write_text(yaml.safe_dump({"robot": {"named": {pose: q}}}))
    assert_refused(runner.invoke(app, ["config", "check", str(cfg)]), f"robot.named.{pose}", joint, "joint limits")
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--config", str(cfg)]), f"robot.named.{pose}")
    robot = yaml.safe_load(ROBOT_YAML.read_text())
    robot["robot"]["named"] = {pose: q}
    cfg.write_text(yaml.safe_dump(robot))
    assert_refused(runner.invoke(app, ["ros", "run", "--config", str(cfg)]), f"robot.named.{pose}", joint)
    assert nothing_moves == {"built": 0, "motions": 0}


def test_config_check_refuses_procedural_ranges_that_draw_an_implausible_vine(tmp_path: Path, nothing_moves) -> None:
    cfg = tmp_path / "thick.yaml"
    cfg.write_text("sim:\n  procedural: {cane_diameter_mm: [40, 60]}\n")
    what = "(sim.procedural): organ"
    assert_refused(runner.invoke(app, ["config", "check", str(cfg)]), str(cfg), what, "mm is beyond 15 mm")
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--config", str(cfg)]), what)
    assert nothing_moves["motions"] == 0


def test_the_shipped_configs_pass() -> None:
    for path in (ROOT / "config" / "default.yaml", *sorted((ROOT / "examples" / "configs").glob("*.yaml"))):
        r = runner.invoke(app, ["config", "check", str(path)])
        assert r.exit_code == 0, (path, r.output)
    mission.ros_mission.load_robot_config(ROBOT_YAML)


# ---------------------------------------------------------------------------------------------- --report
def _report_cases(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    afile = tmp_path / "afile"
    afile.write_text("x")
    full = tmp_path / "full"
    full.mkdir()
    (full / "events.jsonl").write_text('{"seq": 1, "kind": "mission_start", "robot_time": 0.0}\n')
    return {"a file": (afile, "is not a directory"), "under a file": (afile / "sub", "Not a directory"),
            "/proc/x": (Path("/proc/x"), "cannot write"), "/dev/null/x": (Path("/dev/null/x"), "cannot write"),
            "not empty": (full, "not empty: give a new or empty directory")}


@pytest.mark.parametrize("case", ["a file", "under a file", "/proc/x", "/dev/null/x", "not empty"])
def test_a_bad_report_directory_is_refused_before_the_mission_is_built(tmp_path: Path, case: str,
                                                                       nothing_moves) -> None:
    path, what = _report_cases(tmp_path)[case]
    before = sorted(p.name for p in path.iterdir()) if path.is_dir() else None
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--report", str(path)]), f"--report {path}", what)
    assert nothing_moves == {"built": 0, "motions": 0}
    if before is not None:
        assert sorted(p.name for p in path.iterdir()) == before  # an old report is left as it was
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"report_dir": str(path)}))
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--config", str(cfg)]), f"report_dir {path}", what)


def test_ros_run_refuses_a_bad_report_directory_before_it_connects(tmp_path: Path, monkeypatch) -> None:
    path, what = _report_cases(tmp_path)["not empty"]
    monkeypatch.setattr(mission.ros_mission, "run_ros_mission", lambda *a, **k: pytest.fail("connected"))
    assert_refused(runner.invoke(app, ["ros", "run", "--config", str(ROBOT_YAML), "--report", str(path)]), what)
    assert mission.ros_mission.main(["run", "--config", str(ROBOT_YAML), "--report", str(path)]) == 2


def test_the_event_log_never_appends_to_an_old_log(tmp_path: Path) -> None:
    log = EventLog(tmp_path / "rep")
    log.emit("mission_start", 0.0)
    log.close()
    with pytest.raises(ReportDirError, match="already holds a mission's events.jsonl"):
        EventLog(tmp_path / "rep")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ReportDirError, match="exists and is not a directory"):
        EventLog(tmp_path / "afile")
    with pytest.raises(ReportDirError, match="cannot write"):
        EventLog("/proc/x")
    assert len((tmp_path / "rep" / "events.jsonl").read_text().splitlines()) == 1


def test_an_empty_report_directory_is_taken(tmp_path: Path, monkeypatch) -> None:
    from mission.report import prepare_report_dir

    (tmp_path / "empty").mkdir()
    assert prepare_report_dir(tmp_path / "empty") == tmp_path / "empty"
    assert prepare_report_dir(tmp_path / "new" / "deep").is_dir()
    assert list((tmp_path / "new" / "deep").iterdir()) == []  # the write probe is gone


@pytest.mark.parametrize("sink", ["save:/proc/x.rrd", "save:/dev/null/x.rrd", "connect:garbage", "bogus"])
def test_an_unopenable_rerun_sink_is_refused_before_the_mission_is_built(sink: str, nothing_moves) -> None:
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--rerun", sink]), "--rerun")
    assert nothing_moves == {"built": 0, "motions": 0}


# ---------------------------------------------------------------------------------------------- replay
def _event(seq: int, kind: str, **data) -> dict:
    return {"seq": seq, "kind": kind, "robot_time": 0.1 * seq, "wall_time": 1.0, **data}


GOOD = [_event(1, "mission_start", vine="v", seed=0, faults=[]),
        _event(2, "tree", nodes=[{"id": "a", "name": "Root", "type": "Sequence"}], edges=[]),
        _event(3, "tick", tick=1, changed=[["a", "RUNNING", ""]], q=[0.0] * 7, links=[[0, 0, 0], [0, 0, 1]]),
        _event(4, "mission_end", outcome="completed", reason="")]


def _lines(events: list) -> bytes:
    return "".join(json.dumps(e) + "\n" for e in events).encode()


def _report(tmp_path: Path, content: bytes) -> Path:
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "events.jsonl").write_bytes(content)
    return rep


BAD_LOGS = {
    "garbage": (bytes(range(128, 256)) * 20, "line 1: not UTF-8 text"),
    "text": (b"hello\nworld\n", "line 1: not JSON"),
    "array": (_lines(GOOD) + b"[1, 2]\n", "line 5: not a JSON object"),
    "no kind": (_lines([*GOOD, {"seq": 5, "robot_time": 1.0}]), "line 5: missing field 'kind'"),
    "seq a string": (_lines([GOOD[0], {**GOOD[1], "seq": "2"}]), "line 2: field 'seq' has the wrong type"),
    "two missions": (_lines(GOOD + GOOD), "line 5: seq restarts at 1: the log holds more than one mission"),
    "a gap": (_lines([*GOOD[:2], _event(7, "mission_end")]), "line 3: seq 7 after 2"),
    "no start": (_lines([_event(1, "tick", tick=1, changed=[])]), "no mission_start event"),
    "empty": (b"", "holds no events"),
    "torn inside": (b'{"seq": 1, "kind": "mis\n' + _lines(GOOD), "line 1: not JSON"),
    "tree without nodes": (_lines([GOOD[0], _event(2, "tree", edges=[])]), "line 2: tree event: missing field 'nodes'"),
    "tree of numbers": (_lines([GOOD[0], _event(2, "tree", nodes=[1, 2], edges=[])]), "line 2: cannot replay the tree"),
}


@pytest.mark.parametrize("case", list(BAD_LOGS))
def test_replay_names_the_first_bad_line(tmp_path: Path, case: str) -> None:
    content, what = BAD_LOGS[case]
    rep = _report(tmp_path, content)
    assert_refused(runner.invoke(app, ["replay", str(rep)]), str(rep / "events.jsonl"), what)


def test_replay_takes_a_log_cut_short_by_a_kill(tmp_path: Path) -> None:
    log = EventLog(tmp_path / "rep")
    for e in GOOD[:3]:
        log.emit(e["kind"], e["robot_time"], **{k: v for k, v in e.items() if k not in ("seq", "kind", "robot_time",
                                                                                         "wall_time")})
    log.close()
    with open(tmp_path / "rep" / "events.jsonl", "ab") as fh:  # SIGKILL mid-write: the last line torn
        fh.write(b'{"seq": 4, "kind": "ti')
    r = runner.invoke(app, ["replay", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
    assert "replayed 3 events" in r.output and (tmp_path / "rep" / "replay.rrd").stat().st_size > 0


@pytest.mark.parametrize("sink", ["save:/proc/x.rrd", "save:/dev/null/x.rrd", "connect:garbage"])
def test_replay_refuses_a_sink_it_cannot_open(tmp_path: Path, sink: str) -> None:
    rep = _report(tmp_path, _lines(GOOD))
    assert_refused(runner.invoke(app, ["replay", str(rep), "--rerun", sink]), f"--rerun {sink}")


# ---------------------------------------------------------------------------------------------- implausible vines
def _vine(tmp_path: Path, name: str, change) -> Path:
    data = yaml.safe_load(EXAMPLE.read_text())
    change(data)
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _organ(data: dict, oid: int) -> dict:
    return next(o for o in data["organs"] if o["id"] == oid)


VINES = {
    "cane radius": (lambda d: _organ(d, 11).update(radius_mm=2000), "organ 11 (cane).radius_mm: 2000 mm is beyond 15 mm"),
    "cordon radius": (lambda d: _organ(d, 1).update(radius_mm=80), "organ 1 (cordon).radius_mm: 80 mm is beyond 60 mm"),
    "spur radius": (lambda d: _organ(d, 2).update(radius_mm=0.2), "organ 2 (spur).radius_mm: 0.2 mm is below 1 mm"),
    "points in mm": (lambda d: _organ(d, 11).update(points=[[150, 0, 925], [152, 0, 1000], [160, 5, 1120], [170, 10, 1250]]),
                     "organ 11 (cane).points: length 325.877 m is beyond 3 m"),
    "below the ground": (lambda d: _organ(d, 1)["points"][0].__setitem__(2, -0.2),
                         "organ 1 (cordon).points: z -0.200 m is below the ground"),
    "detached": (lambda d: _organ(d, 11).update(points=[[0.15, 0.3, 0.925], [0.15, 0.3, 1.0], [0.16, 0.3, 1.12]],
                                                radius_mm=4),
                 "organ 11 (cane).points: starts 300 mm from its parent's axis, beyond 68 mm"),
}


@pytest.mark.parametrize("case", list(VINES))
def test_an_implausible_vine_names_the_organ_the_value_and_the_bound(tmp_path: Path, case: str,
                                                                     nothing_moves) -> None:
    change, what = VINES[case]
    path = _vine(tmp_path, "v", change)
    assert_refused(runner.invoke(app, ["sim", "vine", "--vine", str(path)]), str(path), what)
    assert_refused(runner.invoke(app, ["mission", "--no-live", "--vine", str(path)]), what)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"sim": {"vine": str(path)}}))
    assert_refused(runner.invoke(app, ["config", "check", str(cfg)]), "sim.vine", what)
    assert nothing_moves["motions"] == 0


@pytest.mark.parametrize(("points", "what"), [
    ([[0.15, 0, 0.925], [0.1, -0.2, 0.7], [0.05, -0.35, 0.6], [0.0, -0.40, 0.55]], "from the robot's base"),
    ([[0.15, 0, 0.925], [0.15, -0.1, 0.7], [0.15, -0.3, 0.45], [0.15, -0.35, 0.40]], "inside the platform"),
])
def test_a_vine_through_the_robot_is_refused_before_anything_moves(tmp_path: Path, points, what: str,
                                                                   nothing_moves) -> None:
    path = _vine(tmp_path, "v", lambda d: _organ(d, 11).update(points=points))
    r = runner.invoke(app, ["mission", "--no-live", "--vine", str(path), "--report", str(tmp_path / "rep")])
    assert_refused(r, str(path), "organ 11 (cane).points", what)
    assert nothing_moves["motions"] == 0 and os.listdir(tmp_path / "rep") == []


@pytest.mark.parametrize(("extra", "names"), [
    (["--ros-args", "-p", "arm.nonsense:=3"], ("'arm.nonsense'",)),
    (["--ros-args", "-p", "camera.max_age_s:=-1"], ("ros2.camera.max_age_s",)),
    (["--ros-args", "-p", "node.status_hz:=fast"], ("ros2.node.status_hz",)),
    (["stray"], ("'stray'", "--ros-args")),
])
def test_ros_run_refuses_bad_ros_arguments_before_it_connects(monkeypatch, extra, names) -> None:
    monkeypatch.setattr(mission.ros_mission, "run_ros_mission", lambda *a, **k: pytest.fail("connected"))
    assert_refused(runner.invoke(app, ["ros", "run", "--config", str(ROBOT_YAML), *extra]), *names)
