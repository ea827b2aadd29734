from __future__ import annotations

import os

import pytest

from bench.parallel import map_jobs


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def test_map_jobs_keeps_the_order_in_processes_and_inline() -> None:
    inline = map_jobs(_square_and_pid, list(range(5)))
    assert [v for v, _ in inline] == [0, 1, 4, 9, 16] and {p for _, p in inline} == {os.getpid()}
    forked = map_jobs(_square_and_pid, list(range(5)), workers=2)
    assert [v for v, _ in forked] == [0, 1, 4, 9, 16] and os.getpid() not in {p for _, p in forked}
    with pytest.raises(ValueError, match="workers"):
        map_jobs(_square_and_pid, [1], workers=0)
