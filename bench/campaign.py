"""``vineprune campaign``: many seeded missions on procedural vines, each with a random mix of faults and operator
actions, and the invariants every mission must keep whatever happened to it.

A campaign mission is small (424 x 240 frames, 2-3 regions per side of the trunk) so that hundreds run in minutes;
it keeps the mission's detect poses (three yaws along the row, each level and tilted up at the canopy): their frames
put into the planning scene the wood no scan sees, which the arm meets on its way between regions without them. The
faults still reach every branch: the hardware's (motion aborts, jams, the shears' own faults, dropped, late and
misplaced frames, depth holes, stale joint states, e-stops held or cleared), the planner's and the segmenter's
(``sim_hw.fault_injection``), and the operator's (a stop, a pause) at random times."""

from __future__ import annotations

import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from bench.parallel import map_jobs
from mission.config import Config
from mission.outcome import FINISHED

SAFE_ENDS = (*FINISHED, "stopped", "aborted", "timeout")  # "failed" is an internal error: a broken invariant


def campaign_config(base: Config | None = None) -> Config:
    """The campaign's small mission (see the module docstring) on top of ``base``."""
    cfg = base.model_copy(deep=True) if base is not None else Config()
    cfg.sim.camera.width, cfg.sim.camera.height = 424, 240
    cfg.sim.procedural.regions_per_side = (2, 3)
    cfg.mission.segmentation_noise = "thesis"
    return cfg


def draw_faults(rng: np.random.Generator) -> list[str]:
    """One to four faults, each kind at most once, with random triggers."""
    def p(lo: float, hi: float) -> str:
        return f"p={rng.uniform(lo, hi):.2f}"

    def cut() -> int:
        return int(rng.integers(1, 5))

    menu = {
        "exec_abort": lambda: f"exec_abort@{p(0.05, 0.3)}" if rng.uniform() < 0.5 else f"exec_abort@cut={cut()}",
        "shears_jam": lambda: f"shears_jam@{p(0.1, 0.6)}",
        "shears_fault": lambda: f"shears_fault@cut={cut()}",
        "camera_drop": lambda: f"camera_drop@{p(0.05, 0.5)}",
        "depth_holes": lambda: f"depth_holes@{p(0.1, 0.6)}",
        "plan_fail": lambda: f"plan_fail@{p(0.05, 0.3)}",
        "missed_detection": lambda: f"missed_detection@{p(0.05, 0.4)}",
        "false_detection": lambda: f"false_detection@{p(0.05, 0.4)}",
        "joint_states_stale": lambda: f"joint_states_stale@cut={cut()},for={rng.uniform(0.3, 2.0):.1f}",
        "slow_camera": lambda: f"slow_camera@{p(0.1, 0.6)},lag={rng.uniform(0.05, 0.8):.2f}",
        "pose_error": lambda: f"pose_error@{p(0.05, 0.5)},by={rng.uniform(0.01, 0.1):.3f}",
        "estop": lambda: (f"estop@cut={cut()}" if rng.uniform() < 0.5 else f"estop@t={rng.uniform(5, 60):.1f}")
        + (f",clear={rng.uniform(1, 20):.1f}" if rng.uniform() < 0.7 else ""),
    }
    kinds = rng.choice(sorted(menu), size=int(rng.integers(1, 5)), replace=False)
    return [menu[str(k)]() for k in kinds]


def draw_operator(rng: np.random.Generator) -> dict:
    """What the operator does: nothing, a stop at a random robot time, or a pause (held for up to a second of wall
    time) at a random robot time, resumed."""
    u = rng.uniform()
    if u < 0.15:
        return {"stop_at_s": round(float(rng.uniform(2, 80)), 1)}
    if u < 0.3:
        return {"pause_at_s": round(float(rng.uniform(2, 60)), 1), "pause_wall_s": round(float(rng.uniform(0.2, 1.0)), 2)}
    return {}


def plan_campaign(missions: int, seed: int) -> list[dict]:
    """The campaign's missions: vine seed, faults and operator actions of each, all drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    return [{"seed": int(seed * 100_000 + i + 1), "faults": draw_faults(rng), "operator": draw_operator(rng)}
            for i in range(missions)]


def _operator(actions: dict):
    state: dict[str, float] = {}

    def on_tick(runner) -> None:
        now = runner.hardware.clock.now()
        if "stop_at_s" in actions and now >= actions["stop_at_s"] and "stopped" not in state:
            state["stopped"] = now
            runner.request_stop("stopped by the campaign's operator")
        if "pause_at_s" in actions and now >= actions["pause_at_s"] and "paused" not in state:
            state["paused"] = time.monotonic()
            runner.pause()
        if "paused" in state and "resumed" not in state and time.monotonic() - state["paused"] >= actions["pause_wall_s"]:
            state["resumed"] = now
            runner.resume()

    return on_tick


def check_log(report: Path, summary: dict) -> list[str]:
    """What is wrong with a mission's event log against its summary ([] when nothing): it must load as one mission's
    well-formed log (``mission.report.load_event_log``: every line a JSON event, seq without a gap), end with
    ``mission_end`` and the summary's outcome, hold as many executed cuts as the summary and no internal error."""
    from mission.report import EventLogError, load_event_log

    try:
        events = [e for _, e in load_event_log(report)]
    except EventLogError as e:
        return [str(e)]
    broken: list[str] = []
    if events[-1]["kind"] != "mission_end" or events[-1].get("outcome") != summary["outcome"]:
        broken.append("the log does not end with the summary's outcome")
    cuts = sum(e["kind"] == "cut" and e.get("status") == "executed" for e in events)
    if cuts != summary["cuts_executed"]:
        broken.append(f"the log has {cuts} executed cuts, the summary {summary['cuts_executed']}")
    errors = [e for e in events if e["kind"] == "internal_error"]
    if errors:
        broken.append(f"internal error: {errors[0].get('error')}")
    return broken


def check_mission(summary: dict) -> list[str]:
    """The invariants of a mission's end, from its summary ([] when all hold)."""
    broken: list[str] = []
    fs = summary.get("final_state") or {}
    if summary["outcome"] not in SAFE_ENDS:
        broken.append(f"outcome {summary['outcome']}: {summary.get('reason')}")
    if fs.get("shears") != "open":
        broken.append(f"shears {fs.get('shears')}")
    if not fs.get("arm_at_rest"):
        broken.append(f"the arm still moves ({fs.get('max_joint_speed_rad_s')} rad/s)")
    if fs.get("in_canopy") and not fs.get("estop"):
        broken.append("the arm was left in the canopy without an e-stop holding it")
    if summary.get("collisions"):
        broken.append(f"{summary['collisions']} collisions")
    if summary.get("limit_violations"):
        broken.append(f"{summary['limit_violations']} limit violations")
    return broken


def run_campaign_mission(job: dict) -> dict:
    """One campaign mission (``job`` from ``plan_campaign`` with its ``config``): its outcome and the invariants it
    broke (a Python exception escaping the mission is one, with its last line). A vine the fake refuses (it grows
    through the folded arm, say) is outcome ``refused``: bad input, nothing moved."""
    from mission.sim_mission import build_sim_mission
    from mission.summary import write_summary
    from sim_hw.vine import VineError

    cfg: Config = job["config"].model_copy(deep=True)
    cfg.sim.seed = job["seed"]
    t0 = time.perf_counter()
    out: dict[str, Any] = {"seed": job["seed"], "faults": job["faults"], "operator": job["operator"]}
    with tempfile.TemporaryDirectory(prefix="vineprune-campaign-") as tmp:
        report = Path(tmp) / "report"
        try:
            try:
                runner, sim, log = build_sim_mission(cfg, faults=job["faults"], report_dir=report)
            except VineError as e:  # bad input, refused before anything moved (the CLI's exit 2): no mission to check
                out.update(outcome="refused", reason=str(e), broken=[], wall_s=round(time.perf_counter() - t0, 2))
                return out
            result = runner.run(on_tick=_operator(job["operator"]))
            summary = write_summary(result, sim, cfg, log)
            out.update(outcome=summary["outcome"], reason=summary["reason"],
                       cuts=f"{summary['cuts_executed']}/{summary['cuts_planned']}",
                       estop_held=bool(summary["final_state"].get("estop")),
                       broken=check_mission(summary) + check_log(report, summary))
        except Exception as e:  # noqa: BLE001 - a traceback is a broken invariant, reported with the mission's seed
            out.update(outcome="exception", reason=f"{type(e).__name__}: {e}",
                       broken=[f"traceback: {traceback.format_exc().strip().splitlines()[-1]}"])
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return out


def campaign(missions: int, seed: int = 0, workers: int = 1, config: Config | None = None, on_done=None) -> dict:
    """Run the campaign: the counts of outcomes and of broken invariants, the seeds (with their faults) of every
    mission that broke one, so that it can be run again (``vineprune mission --seed S --fault ...``)."""
    if missions < 1:
        raise ValueError(f"missions: expected at least 1, got {missions}")
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    cfg = campaign_config(config)
    jobs = [{**j, "config": cfg} for j in plan_campaign(missions, seed)]
    t0 = time.perf_counter()
    done = map_jobs(run_campaign_mission, jobs, workers, on_done=on_done)
    bad = [d for d in done if d["broken"]]
    return {
        "bench": "campaign", "missions": missions, "seed": seed, "workers": workers,
        "kept_every_invariant": missions - len(bad),
        "outcomes": dict(Counter(d["outcome"] for d in done)),
        "estop_held": sum(d.get("estop_held", False) for d in done),
        "refused": [{"seed": d["seed"], "reason": d["reason"]} for d in done if d["outcome"] == "refused"],
        "faults_drawn": dict(Counter(f.split("@")[0] for d in done for f in d["faults"])),
        "operator_stops": sum("stop_at_s" in d["operator"] for d in done),
        "operator_pauses": sum("pause_at_s" in d["operator"] for d in done),
        "broken": [{k: d[k] for k in ("seed", "faults", "operator", "outcome", "reason", "broken")} for d in bad],
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "mission_wall_s_median": round(float(np.median([d["wall_s"] for d in done])), 2),
    }
