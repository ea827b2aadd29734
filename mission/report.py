"""The mission report: an append-only JSONL event log written as the mission runs, and a summary."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.floating | np.integer | np.bool_):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    return v


class ReportDirError(ValueError):
    """A report directory that cannot take a mission's report; the message names it and says why (exit 2)."""


def prepare_report_dir(directory: str | Path) -> Path:
    """Make ``directory`` ready for a new mission's report before anything moves: a new or empty directory that can
    be written (created, with its parents, when missing). ReportDirError (one line naming it) for a path that is a
    file, a directory that holds something (a second mission never appends to an old log), or a place that cannot
    be created or written (``/proc/x``, ``/dev/null/x``, a read-only file system)."""
    p = Path(directory)
    if p.exists() and not p.is_dir():
        raise ReportDirError(f"{p}: exists and is not a directory (the report needs a new or empty directory)")
    if p.is_dir():
        try:
            entries = next(iter(p.iterdir()), None)
        except OSError as e:
            raise ReportDirError(f"{p}: cannot list the report directory: {e.strerror or e}") from None
        if entries is not None:
            raise ReportDirError(f"{p}: not empty: give a new or empty directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".vineprune-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ReportDirError(f"{p}: cannot write the report there: {e.strerror or e}") from None
    return p


class EventLog:
    """Append-only JSONL: each event is one line, flushed at once (a killed run keeps every event) and
    fsynced (tree ticks excepted, they are many), so it survives the machine too. One log a mission: a
    directory that already holds an ``events.jsonl`` (or cannot be written) is refused with ReportDirError."""

    def __init__(self, directory: str | Path | None, media: bool = False) -> None:
        self.directory = Path(directory) if directory is not None else None
        self._fh = None
        self.count = 0
        self.media = media and self.directory is not None  # also write frames and clouds (for replay)
        self._subscribers: list = []
        self._taps: list = []
        self._memory: dict[str, dict] = {}
        if self.directory is not None:
            try:
                self.directory.mkdir(parents=True, exist_ok=True)
                self._fh = open(self.directory / "events.jsonl", "x", encoding="utf-8")  # noqa: SIM115
            except FileExistsError:  # never appended to an old log
                what = ("already holds a mission's events.jsonl: give a new or empty directory"
                        if self.directory.is_dir() else "exists and is not a directory")
                raise ReportDirError(f"{self.directory}: {what}") from None
            except OSError as e:
                raise ReportDirError(f"{self.directory}: cannot write the report there: {e.strerror or e}") from None

    def subscribe(self, fn) -> None:
        """Call ``fn(event)`` with every event as it is emitted (the live rerun recorder)."""
        self._subscribers.append(fn)

    def tap(self, fn) -> None:
        """Call ``fn(kind, robot_time, data)`` with every event once it is written; unlike a
        subscriber, a tap neither makes the log active nor asks for media (the ROS 2 node republishes the events)."""
        self._taps.append(fn)

    @property
    def active(self) -> bool:
        """Whether events go anywhere (a file or a listener)."""
        return self._fh is not None or bool(self._subscribers)

    @property
    def wants_media(self) -> bool:
        """Whether frames and clouds should be kept: for the report (media on) or a live recorder."""
        return self.media or bool(self._subscribers)

    def emit(self, kind: str, robot_time: float, **data: Any) -> None:
        self._write(kind, robot_time, data)
        for tap in self._taps:
            tap(kind, robot_time, data)

    def _write(self, kind: str, robot_time: float, data: dict[str, Any]) -> None:
        self.count += 1
        if self._fh is None and not self._subscribers:
            return
        rec = {"seq": self.count, "kind": kind, "robot_time": round(float(robot_time), 4),
               "wall_time": round(time.time(), 4), **_jsonable(data)}
        for fn in self._subscribers:
            fn(rec)
        if self._fh is None:
            return
        self._fh.write(json.dumps(rec) + "\n")
        self._fh.flush()  # in the OS's hands: a killed process loses nothing
        if kind != "tick":  # and on disk for every event that is not a tree tick
            os.fsync(self._fh.fileno())

    def save_arrays(self, name: str, **arrays: np.ndarray) -> str | None:
        """Keep bulky data beside the log (``media/NAME.npz``) when media is on; returns the relative path.
        A live recorder without a report directory gets the arrays in memory instead (``memory:`` names)."""
        if self.directory is not None and self.media:
            rel = f"media/{name}.npz"
            (self.directory / "media").mkdir(exist_ok=True)
            np.savez(self.directory / rel, **arrays)  # type: ignore[arg-type]  # numpy types **kwds as allow_pickle
            return rel
        if self._subscribers:
            self._memory[name] = arrays
            return f"memory:{name}"
        return None

    def load_arrays(self, ref: str) -> dict[str, np.ndarray] | None:
        if ref.startswith("memory:"):
            return self._memory.pop(ref[7:], None)
        if self.directory is None or not (self.directory / ref).is_file():
            return None
        with np.load(self.directory / ref) as data:
            return {k: data[k] for k in data.files}

    def write_json(self, name: str, data: dict) -> None:
        if self.directory is None:
            return
        tmp = self.directory / f".{name}.tmp"
        tmp.write_text(json.dumps(_jsonable(data), indent=1))
        tmp.replace(self.directory / name)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class EventLogError(ValueError):
    """A report's event log that is not one mission's well-formed log; the message names the line and why."""


# Fields every event has (``EventLog._write``), and those the recorder needs of some kinds.
EVENT_FIELDS: dict[str, type | tuple[type, ...]] = {"seq": int, "kind": str, "robot_time": (int, float)}
KIND_FIELDS: dict[str, tuple[str, ...]] = {"tree": ("nodes", "edges"), "tick": ("tick",),
                                           "frame": ("K", "T_base_camera", "width", "height")}


def _event_problem(rec: object, prev_seq: int | None) -> str | None:
    """What is wrong with one parsed line of a log, after the line whose seq was ``prev_seq``; None when nothing."""
    if not isinstance(rec, dict):
        return f"not a JSON object (a JSON {type(rec).__name__})"
    for name, kind in EVENT_FIELDS.items():
        if name not in rec:
            return f"missing field {name!r}"
        if not isinstance(rec[name], kind) or isinstance(rec[name], bool):
            return f"field {name!r} has the wrong type (got {rec[name]!r})"
    for name in KIND_FIELDS.get(rec["kind"], ()):
        if name not in rec:
            return f"{rec['kind']} event: missing field {name!r}"
    seq = rec["seq"]
    if prev_seq is None and seq != 1:
        return f"seq {seq}, expected 1 (the start of the log is missing)"
    if prev_seq is not None and seq == 1:
        return "seq restarts at 1: the log holds more than one mission"
    if prev_seq is not None and seq != prev_seq + 1:
        return f"seq {seq} after {prev_seq}: events are missing or out of order"
    return None


def load_event_log(directory: str | Path) -> list[tuple[int, dict]]:
    """Every event of a report's ``events.jsonl`` with its line number, checked first: each line a JSON object with
    ``seq``, ``kind`` and ``robot_time``, seq counting up from 1, one ``mission_start``. A torn last line (no newline
    at its end: the process was killed while writing it) is left out, as ``read_events`` does; anything else wrong
    raises EventLogError naming the file, the line and why."""
    path = Path(directory) / "events.jsonl"
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise EventLogError(f"{path}: cannot read it: {e.strerror or e}") from None
    lines = raw.split(b"\n")
    torn = lines.pop()  # after the last newline: empty, or a line the kill cut short
    out: list[tuple[int, dict]] = []
    starts = 0
    for n, line in enumerate([*lines, torn] if torn else lines, start=1):
        last_torn = bool(torn) and n == len(lines) + 1 and bool(out)  # a kill's torn line, after complete ones
        try:
            rec = json.loads(line.decode("utf-8"))
        except UnicodeDecodeError:
            if last_torn:
                break
            raise EventLogError(f"{path} line {n}: not UTF-8 text") from None
        except json.JSONDecodeError as e:
            if last_torn:
                break
            raise EventLogError(f"{path} line {n}: not JSON ({e.msg}, column {e.colno})") from None
        problem = _event_problem(rec, out[-1][1]["seq"] if out else None)
        if problem is None and rec["kind"] == "mission_start":
            starts += 1
            if starts > 1:
                problem = "a second mission_start: the log holds more than one mission"
        if problem is not None:
            raise EventLogError(f"{path} line {n}: {problem}")
        out.append((n, rec))
    if not out:
        raise EventLogError(f"{path}: holds no events (not a mission's log)")
    if not starts:
        raise EventLogError(f"{path}: no mission_start event (not a mission's log)")
    return out


def read_events(directory: str | Path) -> list[dict]:
    """Every complete event line of a report (a torn last line from a kill is skipped)."""
    out = []
    with open(Path(directory) / "events.jsonl", encoding="utf-8") as fh:
        for line in fh:
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out
