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
    """Append-only JSONL: each event is one line, flushed and fsynced, so a killed run keeps them all."""

    def __init__(self, directory: str | Path | None) -> None:
        self.directory = Path(directory) if directory is not None else None
        self._fh = None
        self.count = 0
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.directory / "events.jsonl", "a", encoding="utf-8")  # noqa: SIM115

    def emit(self, kind: str, robot_time: float, **data: Any) -> None:
        self.count += 1
        if self._fh is None:
            return
        rec = {"seq": self.count, "kind": kind, "robot_time": round(float(robot_time), 4),
               "wall_time": round(time.time(), 4), **_jsonable(data)}
        self._fh.write(json.dumps(rec) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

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
