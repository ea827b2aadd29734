from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from sim_hw.clock import SimClock
from trees.report import EventLog, read_events

ROOT = Path(__file__).resolve().parents[1]


def test_event_log_survives_sigkill(tmp_path: Path) -> None:
    code = (
        "import sys, time\n"
        "from trees.report import EventLog\n"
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


FORBIDDEN = {
    "perception": {"py_trees", "hardware", "sim_hw", "trees", "behaviours"},
    "planning": {"py_trees", "hardware", "sim_hw", "trees", "behaviours"},
    "hardware": {"sim_hw", "trees", "behaviours", "py_trees"},
}


def test_dependencies_point_one_way() -> None:
    for package, banned in FORBIDDEN.items():
        for f in (ROOT / package).rglob("*.py"):
            tree = ast.parse(f.read_text())
            for node in ast.walk(tree):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module:
                    names = [node.module]
                for n in names:
                    assert n.split(".")[0] not in banned, f"{f.relative_to(ROOT)} imports {n}"
