"""Work that takes longer than a tick (planning, fusion) runs as a job the behaviour polls.

``InlineJobs`` runs a job at once on submit (the default on the fake: reproducible, robot time stands
still while the robot thinks, and the thinking is counted as compute time); ``ThreadJobs`` runs it on a
worker thread (on the robot, where the tree must keep ticking)."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any


class InlineJobs:
    def submit(self, fn: Callable[[], Any]) -> Future:
        f: Future = Future()
        try:
            f.set_result(fn())
        except Exception as e:  # noqa: BLE001 - handed to the behaviour, which turns it into a FAILURE
            f.set_exception(e)
        return f

    def shutdown(self) -> None:
        pass


class ThreadJobs:
    def __init__(self, workers: int = 1) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vineprune-job")

    def submit(self, fn: Callable[[], Any]) -> Future:
        return self._pool.submit(fn)

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
