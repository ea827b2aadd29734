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


class EventLog:
    """Append-only JSONL: each event is one line, flushed at once (a killed run keeps every event) and
    fsynced (tree ticks excepted, they are many), so it survives the machine too."""

    def __init__(self, directory: str | Path | None, media: bool = False) -> None:
        self.directory = Path(directory) if directory is not None else None
        self._fh = None
        self.count = 0
        self.media = media and self.directory is not None  # also write frames and clouds (for replay)
        self._subscribers: list = []
        self._taps: list = []
        self._memory: dict[str, dict] = {}
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.directory / "events.jsonl", "a", encoding="utf-8")  # noqa: SIM115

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
