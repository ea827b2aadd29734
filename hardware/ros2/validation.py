"""Counting and logging dropped messages: every drop is counted by reason; the log gets the first of each
reason and then every 100th, so a stream of bad images cannot flood it."""

from __future__ import annotations

import logging
import threading
from collections import Counter


class DropCounter:
    def __init__(self, stream: str, logger: logging.Logger, every: int = 100) -> None:
        self.stream = stream
        self.log = logger
        self.every = every
        self.counts: Counter[str] = Counter()
        self.last: dict[str, str] = {}
        self._lock = threading.Lock()

    def drop(self, reason: str, detail: str) -> None:
        with self._lock:
            self.counts[reason] += 1
            n = self.counts[reason]
            self.last[reason] = detail
        if n == 1 or n % self.every == 0:
            self.log.warning("%s: dropped a message (%s: %s)%s", self.stream, reason, detail,
                             "" if n == 1 else f" [{n} so far]")

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        with self._lock:
            return dict(self.counts)
