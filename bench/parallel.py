"""Independent jobs of an evaluation or a benchmark, side by side in processes."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any


def map_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int = 1,
             on_done: Callable[[Any], None] | None = None) -> list[Any]:
    """``[fn(j) for j in jobs]``, over ``workers`` processes when more than one (in order). ``fn`` must be a
    module-level function. Fork where the platform has it: the workers inherit the imported modules (spawn would
    re-import the caller's ``__main__``). ``on_done`` is called with each result as it comes (a progress bar)."""
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    workers = min(workers, len(jobs))
    done: list[Any] = []
    if workers <= 1:
        results = map(fn, jobs)
        for r in results:
            done.append(r)
            if on_done is not None:
                on_done(r)
        return done
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with mp.get_context(method).Pool(workers) as pool:
        for r in pool.imap(fn, jobs, chunksize=1):
            done.append(r)
            if on_done is not None:
                on_done(r)
    return done
