"""Independent jobs of an evaluation or a benchmark, side by side in processes."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any


def map_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int = 1) -> list[Any]:
    """``[fn(j) for j in jobs]``, over ``workers`` processes when more than one (in order). ``fn`` must be a
    module-level function. Fork where the platform has it: the workers inherit the imported modules (spawn would
    re-import the caller's ``__main__``)."""
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    workers = min(workers, len(jobs))
    if workers <= 1:
        return [fn(j) for j in jobs]
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with mp.get_context(method).Pool(workers) as pool:
        return pool.map(fn, jobs, chunksize=1)
