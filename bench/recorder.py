"""``vineprune bench recorder``: what the rerun recorder costs a mission (compute time with it off and on)."""

from __future__ import annotations

import statistics


def bench_recorder(runs: int = 3, seed: int = 1, config=None, workdir: str | None = None) -> dict:
    """The same mission with the recorder off and on, alternately, ``runs`` times each: compute time
    (mission software, not the simulator) and robot time, medians and the ratio."""
    import tempfile
    from pathlib import Path

    from mission.config import Config
    from mission.recorder import open_stream
    from mission.sim_mission import build_sim_mission

    base = config.model_copy(deep=True) if config is not None else Config()
    base.sim.seed = seed
    tmp = Path(workdir or tempfile.mkdtemp(prefix="vineprune-bench-"))
    off: list[float] = []
    on: list[float] = []
    robot_off: list[float] = []
    robot_on: list[float] = []
    for k in range(runs):
        for recording in (False, True):
            stream = open_stream(f"save:{tmp / f'run{k}.rrd'}") if recording else None
            runner, sim, log = build_sim_mission(base.model_copy(deep=True), recorder_stream=stream)
            res = runner.run()
            if stream is not None:
                stream.flush()
                stream.disconnect()
            (on if recording else off).append(res.compute_time_s)
            (robot_on if recording else robot_off).append(res.robot_time_s)
    med = statistics.median
    return {
        "bench": "recorder",
        "runs": runs,
        "compute_time_s_off_median": round(med(off), 3),
        "compute_time_s_on_median": round(med(on), 3),
        "compute_overhead": round(med(on) / med(off) - 1.0, 4),
        "robot_time_s_off": round(med(robot_off), 3),
        "robot_time_s_on": round(med(robot_on), 3),
        "target_overhead": 0.25,
    }
