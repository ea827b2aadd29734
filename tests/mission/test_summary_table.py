"""The mission's summary table as a person reads it: in a terminal, and piped into a file or a pager."""

from __future__ import annotations

import io

from rich.console import Console

from mission.summary import print_summary


def _summary() -> dict:
    region = {"id": 5, "class": "arm", "status": "incomplete", "decision": "replacement_cut", "cuts_planned": 2,
              "cuts_executed": 1, "cuts_missed": 1, "recoveries": ["next_cut_attempt", "next_cut_attempt", "defer_blocked_cut"]}
    return {"outcome": "completed_with_misses", "cycle_time_s": 150.0, "robot_time_s": 100.0, "compute_blocking_s": 50.0,
            "compute_time_s": 52.0, "regions": [region], "cuts_executed": 1, "cuts_planned": 2}


def test_a_piped_table_keeps_every_decision_status_and_recovery_whole() -> None:
    out = io.StringIO()
    print_summary(Console(file=out, emoji=False), _summary())  # a file: no terminal, 80 columns by default
    text = out.getvalue()
    for word in ("replacement_cut", "incomplete", "executed", "next_cut_attempt x2, defer_blocked_cut"):
        assert word in text, text
    assert "…" not in text.split("cuts 1/2")[0]


def test_a_narrow_terminal_cuts_the_recoveries_short_and_keeps_the_table_on_screen() -> None:
    out = io.StringIO()
    print_summary(Console(file=out, emoji=False, force_terminal=True, width=80, color_system=None), _summary())
    assert max(len(line) for line in out.getvalue().splitlines()) <= 80
    assert "next_cut_at…" in out.getvalue()
