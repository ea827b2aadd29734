from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mission.report import EventLog, read_events
from sim_hw.clock import SimClock

ROOT = Path(__file__).resolve().parents[2]


def test_event_log_survives_sigkill(tmp_path: Path) -> None:
    code = (
        "import sys, time\n"
        "from mission.report import EventLog\n"
        "log = EventLog(sys.argv[1])\n"
        "for i in range(100000):\n"
        "    log.emit('tick', i * 0.1, i=i)\n"
        "    if i == 20: print('ready', flush=True)\n"
        "    time.sleep(0.002)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, cwd=ROOT, text=True)
    assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    time.sleep(0.1)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    events = read_events(tmp_path)
    assert len(events) >= 21
    assert [e["i"] for e in events] == list(range(len(events)))  # nothing lost, nothing out of order


def test_event_log_without_directory_is_a_noop() -> None:
    log = EventLog(None)
    log.emit("x", 0.0)
    log.write_json("s.json", {})
    assert log.count == 1


def test_sim_clock_steps_every_stepper() -> None:
    c = SimClock(step_s=0.01)
    seen: list[float] = []
    c.add_stepper(seen.append)
    c.advance(0.05)
    assert len(seen) == 5 and abs(c.now() - 0.05) < 1e-12
    t0 = time.monotonic()
    rt = SimClock(step_s=0.01, realtime=True)
    rt.advance(0.2)
    assert time.monotonic() - t0 >= 0.18


# The project's packages and the packages each may import (docs/architecture.md): dependencies point one way,
# CLI -> (bench, mission) -> trees -> behaviours -> (perception, planning, hardware) -> core; sim_hw implements the
# interfaces and is chosen at start-up by mission (or bench, or the CLI), never imported below them.
ALLOWED = {
    "core": set(),
    "perception": {"core"},
    "planning": {"core"},
    "hardware": {"core", "perception", "planning"},
    "sim_hw": {"core", "perception", "planning", "hardware"},
    "behaviours": {"core", "perception", "planning", "hardware"},
    "trees": {"core", "behaviours"},
    "mission": {"core", "perception", "planning", "hardware", "sim_hw", "behaviours", "trees"},
    "bench": {"core", "perception", "planning", "hardware", "sim_hw", "behaviours", "trees", "mission"},
    "cli": {"core", "perception", "planning", "hardware", "sim_hw", "behaviours", "trees", "mission", "bench"},
}
# third-party packages kept out of the lower floors: the tree library belongs to the tree and its leaves
NO_PY_TREES = ("core", "perception", "planning", "hardware", "sim_hw")


def _imports(package: str):
    """(file, imported module) of every import statement in ``package``."""
    for f in sorted((ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                yield from ((f, a.name) for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                yield f, node.module


def test_every_top_level_package_is_in_the_layering() -> None:
    found = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"tests"}
    assert found == set(ALLOWED), found ^ set(ALLOWED)


def test_dependencies_point_one_way() -> None:
    """trees never imports the simulator, perception never imports planning, nothing but the CLI imports bench/."""
    for package, allowed in ALLOWED.items():
        for f, name in _imports(package):
            top = name.split(".")[0]
            if top in ALLOWED and top != package:
                assert top in allowed, f"{f.relative_to(ROOT)} imports {name}"
            if package in NO_PY_TREES:
                assert top != "py_trees", f"{f.relative_to(ROOT)} imports {name}"
