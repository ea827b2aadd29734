"""The mission summary (``summary.json``) and its table on the console."""

from __future__ import annotations

from collections import Counter

from rich.console import Console
from rich.table import Table

from mission.report import EventLog
from mission.runner import MissionResult

PIPED_WIDTH = 120  # columns of the summary table when the output is no terminal (the widest decision and status fit)


def build_summary(result: MissionResult, sim=None, extra: dict | None = None) -> dict:
    rec = result.record
    regions = [r.to_json() for r in rec.regions]
    summary = {
        "outcome": result.outcome,
        "reason": result.reason,
        "robot_time_s": round(result.robot_time_s, 3),
        "compute_time_s": round(result.compute_time_s, 3),
        "compute_blocking_s": round(result.compute_blocking_s, 3),
        "cycle_time_s": round(result.cycle_time_s, 3),
        "paused_s": round(result.paused_s, 3),
        "ticks": result.ticks,
        "regions_detected": rec.detections,
        "regions": regions,
        "cuts_planned": sum(r["cuts_planned"] for r in regions),
        "cuts_executed": sum(r["cuts_executed"] for r in regions),
        "cuts_missed": sum(r["cuts_missed"] for r in regions),
        "recoveries": dict(rec.recoveries),
        "final_state": result.final_state,
    }
    if sim is not None:
        ref = sim.report()
        summary.update({
            "collisions": len(ref["collisions"]),
            "touches": ref["touch_summary"]["touches"],
            "touch_deepest_mm": ref["touch_summary"]["deepest_mm"],
            "limit_violations": len(ref["limit_violations"]),
            "shears_closes": [c["outcome"] for c in ref["cuts"]],
            "faults_fired": ref["faults_fired"],
            "referee": ref,
        })
    summary.update(extra or {})
    return summary


def write_summary(result: MissionResult, sim, cfg, log: EventLog, extra: dict | None = None) -> dict:
    from mission.evaluation import evaluate_mission

    extra = dict(extra or {})
    if sim is not None:
        extra.update(evaluate_mission(result, sim, cfg))
    summary = build_summary(result, sim, extra)
    log.emit("mission_end", result.robot_time_s, outcome=result.outcome, reason=result.reason)
    log.write_json("summary.json", summary)
    log.close()
    return summary


def _recoveries(names: list[str]) -> str:
    """A region's recoveries, each once with its count (``next_cut_attempt x2, defer_blocked_cut``): one line of the
    table, however often a cut was retried."""
    counts = Counter(names)
    return ", ".join(f"{n} x{k}" if k > 1 else n for n, k in counts.items()) or "-"


def print_summary(console: Console, summary: dict) -> None:
    """The summary table and the lines after it. Piped or redirected, a console is 80 columns wide and would cut the
    decisions short: there the table is laid out at ``PIPED_WIDTH`` columns."""
    if not console.is_terminal and console.width < PIPED_WIDTH:
        console = Console(file=console.file, width=PIPED_WIDTH, emoji=False)
    cycle = summary.get("cycle_time_s")
    if cycle is None:
        times = f"robot time {summary['robot_time_s']:.1f} s, compute {summary['compute_time_s']:.1f} s"
    else:  # what the operator waits for: the robot's time and the compute the arm stood still for
        paused = summary.get("paused_s") or 0.0
        times = (f"cycle {cycle:.1f} s (robot {summary['robot_time_s']:.1f}" + (f" - paused {paused:.1f}" if paused else "")
                 + f" + compute {summary['compute_blocking_s']:.1f} s)")
    table = Table(title=f"mission {summary['outcome']}: {times}")
    for col in ("region", "class", "status", "decision", "planned", "executed", "missed", "recoveries"):
        if col == "recoveries":  # on one line, cut short on a terminal (summary.json has them all)
            table.add_column(col, no_wrap=True, overflow="ellipsis", max_width=12 if console.is_terminal else 48)
        else:
            table.add_column(col)
    for r in summary["regions"]:
        table.add_row(str(r["id"]), r["class"], r["status"], r["decision"] or "-", str(r["cuts_planned"]),
                      str(r["cuts_executed"]), str(r["cuts_missed"]), _recoveries(r["recoveries"]))
    console.print(table)
    parts = [f"cuts {summary['cuts_executed']}/{summary['cuts_planned']}"]
    for k in ("correct_rate", "collisions", "touches", "touch_deepest_mm", "limit_violations"):
        if k in summary:
            parts.append(f"{k} {summary[k]}")
    if summary.get("reason"):
        parts.append(f"reason: {summary['reason']}")
    console.print("  ".join(parts))
    for line in summary.get("incomplete_causes") or []:
        console.print(f"incomplete, expected region {line}", highlight=False, soft_wrap=True)
