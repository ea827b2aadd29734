"""The ``vineprune`` command line."""

from __future__ import annotations

import contextlib
import json
import logging
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from cli.seg import seg_app
from hardware.interfaces import HardwareError

__version__ = "0.1.0"

app = typer.Typer(
    help="vineprune: behaviour-tree orchestrator for robotic grapevine winter pruning "
    "(Kinova Gen3 + shears + RealSense D405). Runs on a simulated vine by default.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
sim_app = typer.Typer(help="The simulated vineyard: render views, inspect vines.", no_args_is_help=True)
dataset_app = typer.Typer(help="Synthetic datasets for segmentation.", no_args_is_help=True)
bench_app = typer.Typer(help="Benchmarks (not part of the test suite).", no_args_is_help=True)
config_app = typer.Typer(help="The configuration file.", no_args_is_help=True)
robot_app = typer.Typer(help="The robot model.", no_args_is_help=True)
ros_app = typer.Typer(help="ROS 2 Jazzy: run the mission on the robot.", no_args_is_help=True)
eval_app = typer.Typer(help="Evaluations of a stage against the simulated vines' ground truth.", no_args_is_help=True)
app.add_typer(sim_app, name="sim")
app.add_typer(dataset_app, name="dataset")
app.add_typer(bench_app, name="bench")
app.add_typer(config_app, name="config")
app.add_typer(robot_app, name="robot")
app.add_typer(ros_app, name="ros")
app.add_typer(eval_app, name="eval")
app.add_typer(seg_app, name="seg")

console = Console(stderr=False, emoji=False)  # a reason such as "plan_failed:collision: ..." is text, not an emoji code
err_console = Console(stderr=True, emoji=False)

ConfigOpt = Annotated[Path | None, typer.Option("--config", "-c", help="YAML config file (default: built-in defaults).")]
VineOpt = Annotated[str | None, typer.Option("--vine", help="YAML vine file, or procedural:SEED.")]
SeedOpt = Annotated[int | None, typer.Option("--seed", help="Seed of the procedural vine (and of all randomness).")]
SegmenterOpt = Annotated[str | None, typer.Option("--segmenter", help="oracle (the simulator's labels at thesis noise) or "
                                                  "model:FILE (an organ network of vineprune seg train); default: "
                                                  "perception.segmenter.source.")]


def _fail(msg: str, code: int = 2) -> typer.Exit:
    """Print ``error: msg`` on stderr (never wrapped, never read as markup) and give the Exit to raise."""
    err_console.print(f"[bold red]error:[/] {escape(msg)}", highlight=False, soft_wrap=True)
    return typer.Exit(code)


def _load(config: Path | None, seed: int | None = None, vine: str | None = None, faults: list[str] | None = None,
          segmenter: str | None = None):
    """The configuration with the command's options over it; a network segmenter is loaded here, so that a
    checkpoint that cannot be used is a bad input, found before anything moves."""
    from mission.config import ConfigError, load_config
    from mission.segmenters import network_segmenter
    from sim_hw.faults import FaultSpecError, parse_fault

    overrides: dict = {}
    if seed is not None:
        overrides["sim.seed"] = seed
    if vine is not None:
        overrides["sim.vine"] = vine
    if segmenter is not None:
        overrides["perception.segmenter.source"] = segmenter
    try:
        cfg = load_config(config, overrides)
        for f in faults or []:
            parse_fault(f)
        network_segmenter(cfg.perception.segmenter)
    except (ConfigError, FaultSpecError) as e:
        raise _fail(str(e).replace("perception.segmenter.source", "--segmenter") if segmenter is not None else str(e)) from None
    return cfg


def _version(value: bool) -> None:
    if value:
        typer.echo(f"vineprune {__version__}")
        raise typer.Exit()


@app.callback()
def main_callback(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log at INFO level.")] = False,
) -> None:
    logging.basicConfig(level=logging.INFO if verbose else logging.ERROR, format="%(levelname)s %(name)s: %(message)s")


# ---------------------------------------------------------------------------------------------- mission
@app.command()
def mission(
    vine: VineOpt = None,
    seed: SeedOpt = None,
    config: ConfigOpt = None,
    fault: Annotated[list[str] | None, typer.Option("--fault", help="Inject a fault, e.g. shears_jam@p=0.2 (repeatable).")] = None,
    report: Annotated[Path | None, typer.Option("--report", help="Directory for the event log and summary.")] = None,
    realtime: Annotated[bool, typer.Option("--realtime", help="Pace robot time to wall time.")] = False,
    live: Annotated[bool, typer.Option("--live/--no-live", help="Live progress display.")] = True,
    rerun: Annotated[str | None, typer.Option("--rerun", help="Record in rerun: save:FILE.rrd, spawn or connect:URL.")] = None,
    report_media: Annotated[bool, typer.Option("--report-media", help="Keep frames and clouds in the report (replay).")] = False,
    via_ros: Annotated[bool, typer.Option("--via-ros", help="Serve the fake as ROS 2 nodes and run through the adapters.")] = False,
    segmenter: SegmenterOpt = None,
) -> None:
    """Run a whole-vine mission on the kinematic fake (the default hardware).

    Exit code 0 when the vine was pruned (completed); 3 when the mission ran to its end with misses (a line names
    them); 1 when it stopped before its end (stop, e-stop, fault, timeout, error); 2 for bad input, before anything
    moves. SIGINT or SIGTERM stops safely at once (the arm stops smoothly, the shears open, the arm backs out of the
    canopy, the summary is written); a second one cuts the safe stop short. SIGUSR1 pauses (a motion under way stops
    smoothly where it is) or resumes (planned again from there); the mission timeout does not run while paused.
    """
    import signal

    from mission.report import ReportDirError
    from mission.sim_mission import build_sim_mission
    from mission.summary import print_summary, write_summary
    from sim_hw.vine import VineError

    cfg = _load(config, seed, vine, fault, segmenter)
    if realtime:
        cfg.sim.realtime = True
    report_dir = report or (Path(cfg.report_dir) if cfg.report_dir else None)
    if report_dir is not None:
        _prepare_report(report_dir, "--report" if report else "report_dir")
    if via_ros:
        from mission.ros_mission import run_mission_via_ros

        try:
            summary = run_mission_via_ros(cfg, report_dir=report_dir, faults=fault, realtime=realtime)
        except (VineError, ReportDirError) as e:
            raise _fail(str(e)) from None
        from mission.summary import print_summary

        print_summary(console, summary)
        _exit_with(summary.get("outcome", "failed"), summary.get("reason", ""))
        return
    stream = None
    if rerun:
        from mission.recorder import open_stream

        try:
            stream = open_stream(rerun)
        except ValueError as e:
            raise _fail(str(e)) from None
    try:
        runner, sim, log = build_sim_mission(cfg, faults=fault, report_dir=report_dir, media=report_media,
                                             recorder_stream=stream)
    except (VineError, ReportDirError) as e:
        raise _fail(str(e)) from None

    def toggle(_sig, _frame) -> None:
        (runner.resume if runner.bb.get("/operator/paused") else runner.pause)()

    signal.signal(signal.SIGUSR1, toggle)
    with runner.signals_stop():
        if live and sys.stdout.isatty():
            from rich.live import Live

            with Live(console=console, refresh_per_second=4) as display:
                result = runner.run(on_tick=lambda r: display.update(_progress(r)))
        else:
            result = runner.run()
        summary = write_summary(result, sim, cfg, log)  # a late signal must not lose the summary
    if stream is not None:
        stream.flush()
        stream.disconnect()
    print_summary(console, summary)
    if report_dir:
        console.print(f"report: {report_dir}/events.jsonl, {report_dir}/summary.json")
    _exit_with(result.outcome, result.reason)


def _exit_with(outcome: str, reason: str) -> None:
    """End a mission command with the exit status of its outcome (``mission.outcome.exit_code``), and one line saying
    why when the vine was not pruned."""
    from mission.outcome import exit_code

    code = exit_code(outcome)
    if code:
        raise _fail(f"mission {outcome}: {reason or 'see the report'}", code=code)


def _prepare_report(report_dir: Path, option: str = "--report") -> None:
    """A new or empty, writable report directory before anything moves (``mission.report.prepare_report_dir``), else
    exit 2 with one line naming it (and the option or config key that gave it)."""
    from mission.report import ReportDirError, prepare_report_dir

    try:
        prepare_report_dir(report_dir)
    except ReportDirError as e:
        raise _fail(f"{option} {e}") from None


def _progress(runner):
    rec = runner.record
    done = sum(r.status != "pending" for r in rec.regions)
    cuts = sum(c.status == "executed" for r in rec.regions for c in r.cuts)
    return (f"robot time {runner.hardware.clock.now():6.1f} s | regions {done}/{len(rec.regions)} | "
            f"cuts {cuts} | {runner.current_step()}")


@app.command()
def replay(
    report: Annotated[Path, typer.Argument(help="A mission's report directory (finished or killed).")],
    rerun: Annotated[str | None, typer.Option(
        "--rerun", help="save:FILE.rrd, spawn or connect:URL (default: save:REPORT/replay.rrd).")] = None,
) -> None:
    """Rebuild the rerun recording of a mission from its JSONL event log (and its media, when kept)."""
    from mission.recorder import replay as do_replay

    if not (report / "events.jsonl").is_file():
        raise _fail(f"{report}: no events.jsonl (not a mission report)")
    sink = rerun or f"save:{report / 'replay.rrd'}"
    try:
        n = do_replay(report, sink)
    except ValueError as e:
        raise _fail(str(e)) from None
    console.print(f"replayed {n} events to {sink}")


@app.command()
def tree(
    format: Annotated[str, typer.Option("--format", help="ascii, unicode, dot, svg or png.")] = "unicode",
    out: Annotated[Path | None, typer.Option("--out", help="Output file name without extension (dot/svg/png).")] = None,
    config: ConfigOpt = None,
) -> None:
    """Render the mission tree offline."""
    import py_trees

    from trees.mission_tree import create_mission_tree

    cfg = _load(config)
    root = create_mission_tree(cfg.mission)
    if format == "ascii":
        typer.echo(py_trees.display.ascii_tree(root))
    elif format == "unicode":
        typer.echo(py_trees.display.unicode_tree(root))
    elif format in ("dot", "svg", "png"):
        target = out or Path("mission_tree")
        graph = py_trees.display.dot_tree(root)
        path = target.with_suffix(f".{format}")
        path.parent.mkdir(parents=True, exist_ok=True)
        if format == "dot":
            path.write_text(graph.to_string())
        else:
            try:
                getattr(graph, f"write_{format}")(str(path))
            except (FileNotFoundError, OSError) as e:
                raise _fail(f"rendering {format} needs graphviz's `dot` (apt-get install graphviz): {e}") from None
        typer.echo(f"wrote {path}")
    else:
        raise _fail(f"--format: expected ascii, unicode, dot, svg or png, got {format!r}")


# ---------------------------------------------------------------------------------------------- sim
@sim_app.command("render")
def sim_render(
    out: Annotated[Path, typer.Option("--out", help="Output directory.")],
    vine: VineOpt = None,
    seed: SeedOpt = None,
    config: ConfigOpt = None,
    region: Annotated[int | None, typer.Option("--region", help="Face this region (index); default: the whole cordon.")] = None,
    distance: Annotated[float, typer.Option("--distance", help="Camera distance (m).")] = 0.35,
    noise: Annotated[bool, typer.Option("--noise/--no-noise", help="Apply the depth-noise model.")] = True,
) -> None:
    """Render one RGB-D view of a vine: colour, depth (16-bit PNG, mm), class/instance masks, truth JSON."""
    import numpy as np

    from sim_hw.depth_noise import apply_depth_noise
    from sim_hw.export import camera_json, save_depth_mm, save_ids, save_rgb, vine_to_json, write_json
    from sim_hw.fake_camera import intrinsics_from_config
    from sim_hw.renderer import VineRenderer
    from sim_hw.sim import truth_params
    from sim_hw.views import region_view, vine_view
    from sim_hw.vine import VineError
    from sim_hw.vine_yaml import load_vine

    cfg = _load(config, seed, vine)
    if not (0.05 <= distance <= 3.0):
        raise _fail(f"--distance: expected 0.05..3.0 m, got {distance}")
    try:
        v = load_vine(cfg.sim.vine, cfg.sim.seed, cfg.sim.procedural)
    except VineError as e:
        raise _fail(str(e)) from None
    regions = v.region_truth(truth_params(cfg.sim))
    if region is not None and not 0 <= region < len(regions):
        raise _fail(f"--region: the vine has regions 0..{len(regions) - 1}, got {region}")
    T = region_view(regions[region], distance) if region is not None else vine_view(v, max(distance, 0.5))
    K = intrinsics_from_config(cfg.sim.camera)
    rng = np.random.default_rng(cfg.sim.seed)
    res = VineRenderer(v, cfg.sim.camera.min_range_m, cfg.sim.camera.max_range_m).render(T, K, rng)
    depth = res.depth_m
    if noise:
        depth = apply_depth_noise(depth, res.cos_incidence, res.radius_m, K.fx, cfg.sim.depth_noise, rng)
    out.mkdir(parents=True, exist_ok=True)
    save_rgb(out / "color.png", res.rgb)
    save_depth_mm(out / "depth.png", depth)
    save_ids(out / "class.png", res.class_ids)
    save_ids(out / "instance.png", res.instance_ids)
    truth = vine_to_json(v, regions)
    truth["camera"] = camera_json(K, T)
    truth["visible_organs"] = sorted(int(i) for i in np.unique(res.instance_ids) if i)
    write_json(out / "truth.json", truth)
    console.print(f"wrote {out}/color.png depth.png class.png instance.png truth.json "
                  f"({len(truth['visible_organs'])} organs visible)")


@sim_app.command("serve-ros")
def sim_serve_ros(vine: VineOpt = None, seed: SeedOpt = None, config: ConfigOpt = None,
                  fault: Annotated[list[str] | None, typer.Option("--fault", help="Inject a fault (repeatable).")] = None,
                  domain_id: Annotated[int | None, typer.Option("--domain-id", help="ROS_DOMAIN_ID to serve on.")] = None) -> None:
    """Serve the kinematic fake as ROS 2 nodes shaped like the real ones (joint trajectory controller,
    /joint_states, shears service, RealSense-like camera), until Ctrl-C."""
    from sim_hw.ros_nodes import serve_sim
    from sim_hw.vine import VineError

    cfg = _load(config, seed, vine, fault)
    try:
        serve_sim(cfg, faults=fault, domain_id=domain_id)
    except VineError as e:  # the vine is built before any node is served
        raise _fail(str(e)) from None


@sim_app.command("vine")
def sim_vine(vine: VineOpt = None, seed: SeedOpt = None, config: ConfigOpt = None,
             json_out: Annotated[bool, typer.Option("--json", help="Print the vine and truth as JSON.")] = False) -> None:
    """Describe a vine: organ counts and the truth of each pruning region."""
    from sim_hw.expected_cuts import stated_regions
    from sim_hw.export import vine_to_json
    from sim_hw.sim import truth_params
    from sim_hw.vine import VineError
    from sim_hw.vine_yaml import load_vine

    cfg = _load(config, seed, vine)
    try:
        v = load_vine(cfg.sim.vine, cfg.sim.seed, cfg.sim.procedural)
        stated = stated_regions(cfg.sim.vine, v)
    except VineError as e:
        raise _fail(str(e)) from None
    regions = v.region_truth(truth_params(cfg.sim))
    if json_out:
        typer.echo(json.dumps(vine_to_json(v, regions)))
        return
    console.print(f"{v.name}: {v.summary()}")
    for r in regions:
        console.print(r.to_json())
    if stated:
        console.print(f"the expert's statements (regions:) for region roots {sorted(stated)}: they override the "
                      "derived decisions in every score")


# ---------------------------------------------------------------------------------------------- dataset
@dataset_app.command("synth")
def dataset_synth(
    out: Annotated[Path, typer.Option("--out", help="Output directory.")],
    n: Annotated[int, typer.Option("--n", help="Number of images.")] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Seed (vines seed * 1000 + k: sets of other seeds share no vine).")] = 0,
    randomise: Annotated[bool, typer.Option("--randomise/--no-randomise", help="Domain randomisation: backgrounds, "
                                            "exposure, white balance, blur, sensor noise, depth holes.")] = True,
    config: ConfigOpt = None,
) -> None:
    """Write a COCO instance-segmentation dataset (5 organ classes, RLE masks, depth PNGs) of rendered views."""
    from sim_hw.dataset import synth_dataset

    cfg = _load(config)
    if n < 1:
        raise _fail(f"--n: expected at least 1 image, got {n}")
    if out.exists() and not out.is_dir():
        raise _fail(f"--out: {out} exists and is not a directory")
    with _vine_progress("dataset synth", n, "images") as done:
        summary = synth_dataset(out, n, seed, cfg.sim, randomise=randomise, progress=done)
    console.print(summary)


# ---------------------------------------------------------------------------------------------- bench
@bench_app.command("render")
def bench_render_cmd(
    frames: Annotated[int, typer.Option("--frames", help="Frames to time.")] = 30,
    seed: Annotated[int, typer.Option("--seed", help="Vine seed.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    config: ConfigOpt = None,
) -> None:
    """Time an 848x480 RGB-D + masks frame of a procedural vine (target: median <= 150 ms)."""
    from bench.render import bench_render

    cfg = _load(config)
    res = bench_render(cfg.sim, frames=frames, seed=seed)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@bench_app.command("seg")
def bench_seg_cmd(
    model: Annotated[Path | None, typer.Option("--model", help="A checkpoint (default: the CPU configuration untrained, "
                                               "for its time alone).")] = None,
    frames: Annotated[int, typer.Option("--frames", help="Frames to time.")] = 10,
    seed: Annotated[int, typer.Option("--seed", help="Vine seed.")] = 0,
    reference: Annotated[bool, typer.Option("--reference/--no-reference", help="Also time the thesis' ResNet-50 FPN.")] = True,
    threads: Annotated[int | None, typer.Option("--threads", help="Torch threads (default: torch's).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    config: ConfigOpt = None,
) -> None:
    """Time the organ network on 848x480 rendered frames (target: median <= 1.0 s on this CPU), beside the thesis'
    ResNet-50 FPN."""
    from bench.seg import bench_seg
    from perception.network.checkpoint import CheckpointError

    cfg = _load(config)
    if frames < 1:
        raise _fail(f"--frames: expected at least 1, got {frames}")
    try:
        res = bench_seg(model, cfg.sim, frames=frames, seed=seed, reference=reference, threads=threads,
                        score_threshold=cfg.perception.segmenter.score_threshold)
    except CheckpointError as e:
        raise _fail(f"--model: {e}") from None
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@bench_app.command("fusion")
def bench_fusion_cmd(
    regions: Annotated[int, typer.Option("--regions", help="Pruning regions to scan and fuse.")] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the vines.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    segmenter: SegmenterOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Scan and fuse pruning regions (oracle segmenter at thesis noise or the organ network, depth noise, injected
    pose errors)."""
    from bench.fusion import bench_fusion

    cfg = _load(config, segmenter=segmenter)
    if regions < 1:
        raise _fail(f"--regions: expected at least 1, got {regions}")
    res = bench_fusion(regions=regions, seed=seed, sim=cfg.sim, fusion=cfg.perception.fusion,
                       segmenter=cfg.perception.segmenter)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@eval_app.command("rules")
def eval_rules_cmd(
    vines: Annotated[int, typer.Option("--vines", help="Procedural vines a seed (vine seeds SEED * 1000 + k).")] = 40,
    seed: Annotated[int | None, typer.Option("--seed", help="Seed of the vines (default 0).")] = None,
    seeds: Annotated[str | None, typer.Option("--seeds", help="Several seeds instead of --seed, side by side: 2-6, "
                                              "0,1,4, or development (0-1), validation (2-6), all (0-6).")] = None,
    noise: Annotated[str, typer.Option("--noise", help="perfect (true masks and depth) or thesis (Tables 4.4 / 4.7, "
                                       "D405 depth noise).")] = "thesis",
    workers: Annotated[int | None, typer.Option("--workers", help="Processes (default: the machine's cores).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    records: Annotated[Path | None, typer.Option("--records", help="Also write one JSON line per region (vine, region, "
                                                 "expected and planned decision, category, details) to this file.")] = None,
    segmenter: SegmenterOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Scan, fuse and plan every pruning region of procedural vines and score the cuts in the thesis'
    categories (Table 5.1). Targets: correct >= 0.98 (perfect), >= 0.85 and thickness MAE <= 1 mm (thesis).
    With --seeds: each seed's rates with their 95 % interval, and the development and validation seeds' mean,
    worst and pooled rates against the validation targets (perfect: every seed >= 0.98, mean >= 0.985; thesis:
    every seed >= 0.85, mean >= 0.90, thickness MAE <= 0.5 mm)."""
    from bench.eval_rules import eval_rules, eval_rules_seeds, parse_seeds

    cfg = _load(config, segmenter=segmenter)
    if noise not in ("perfect", "thesis"):
        raise _fail(f"--noise: expected perfect or thesis, got {noise!r}")
    if vines < 1:
        raise _fail(f"--vines: expected at least 1, got {vines}")
    if workers is not None and workers < 1:
        raise _fail(f"--workers: expected at least 1, got {workers}")
    if records is not None and not records.parent.is_dir():
        raise _fail(f"--records: no such directory {str(records.parent)!r}")
    if seed is not None and seeds is not None:
        raise _fail("--seed and --seeds: give one of them, not both")
    try:
        seed_list = None if seeds is None else parse_seeds(seeds)
    except ValueError as e:
        raise _fail(f"--{e}") from None
    recs: list[dict] = []
    kwargs = {"vines": vines, "noise": noise, "sim": cfg.sim, "fusion": cfg.perception.fusion, "rules": cfg.rules,
              "workers": workers, "records": recs,
              **({"segmenter": cfg.perception.segmenter} if cfg.perception.segmenter.model_path else {})}
    total = vines * (1 if seed_list is None else len(seed_list))
    with _vine_progress("eval rules", total) as done:
        if seed_list is None:
            res = eval_rules(seed=seed or 0, on_done=done, **kwargs)
        else:
            res = eval_rules_seeds(seed_list, on_done=done, **kwargs)
    if records is not None:
        records.write_text("".join(json.dumps(r) + "\n" for r in recs))
    if json_out:
        typer.echo(json.dumps(res))
    elif seed_list is None:
        typer.echo("\n".join(f"{k}: {v}" for k, v in res.items()))
    else:
        typer.echo(_seeds_table(res))


@contextlib.contextmanager
def _vine_progress(what: str, total: int, unit: str = "vines"):
    """A progress bar on stderr (a terminal only) over ``total`` vines; yields the callback that advances it."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn(what), BarColumn(), MofNCompleteColumn(), TextColumn(unit), TimeElapsedColumn(),
                  console=err_console, transient=True, disable=not err_console.is_terminal) as bar:
        task = bar.add_task(what, total=total)
        yield lambda _result: bar.update(task, advance=1)


def _seeds_table(res: dict) -> str:
    """``eval rules --seeds``' text: one row a seed, then one line a set of seeds."""
    def ci(v: list | None) -> str:
        return "" if v is None else f"[{v[0]:.3f}, {v[1]:.3f}]"

    def rate(v: float | None) -> str:
        return "-" if v is None else f"{v:.4f}"

    head = ("seed", "set", "regions", "correct", "95% CI", "strict", "length", "cane", "case", "incomplete", "MAE mm")
    rows = [head]
    for r in res["per_seed"]:
        c = r["counts"]
        rows.append((str(r["seed"]), r["set"], str(r["regions"]), rate(r["correct_rate"]), ci(r["correct_rate_ci95"]),
                     rate(r.get("correct_rate_strict")),
                     str(c["incorrect_length"]), str(c["incorrect_cane"]), str(c["incorrect_case"]),
                     str(c["incomplete_pruning"]),
                     "-" if r["thickness_mae_mm"] is None else f"{r['thickness_mae_mm']:.3f}"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip() for row in rows]
    lines.append("")
    for name, st in res["sets"].items():
        t = st["targets"]
        target = f"every seed >= {t['worst']}, mean >= {t['mean']}" + (f", MAE <= {t['mae_mm']} mm" if "mae_mm" in t else "")
        met = ("met" if st["targets_met"] else "not met") if name == "validation" else "for reference"
        lines.append(f"{name} ({', '.join(map(str, st['seeds']))}): mean {rate(st['mean_correct_rate'])}, worst "
                     f"{rate(st['worst_correct_rate'])} (seed {st['worst_seed']}), pooled "
                     f"{rate(st['pooled_correct_rate'])} {ci(st['pooled_correct_rate_ci95'])} of {st['regions']} regions,"
                     f" MAE {st['mean_thickness_mae_mm']} mm; strict mean {rate(st.get('mean_correct_rate_strict'))};"
                     f" targets ({target}): {met}")
    lines.append(f"noise {res['noise']}, {res['vines']} vines a seed, {res['wall_s']} s; correct: against the expert "
                 "within the tolerance of sim.expert, strict: the table's own side of every threshold")
    return "\n".join(lines)


@bench_app.command("ros")
def bench_ros_cmd(
    seed: Annotated[int, typer.Option("--seed", help="Vine seed.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    config: ConfigOpt = None,
) -> None:
    """ROS 2 over Fast DDS on loopback: command-to-motion latency, joint-state rate, dropped frames, and the
    mission's robot time over ROS against in process."""
    from bench.ros import bench_ros

    cfg = _load(config)
    res = bench_ros(cfg, seed=seed)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@bench_app.command("recorder")
def bench_recorder_cmd(
    runs: Annotated[int, typer.Option("--runs", help="Missions with and without the recorder each.")] = 3,
    seed: Annotated[int, typer.Option("--seed", help="Vine seed.")] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    config: ConfigOpt = None,
) -> None:
    """The rerun recorder's cost: the same mission off and on, alternately (target: compute +25 % at most)."""
    from bench.recorder import bench_recorder

    cfg = _load(config)
    res = bench_recorder(runs=runs, seed=seed, config=cfg)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@bench_app.command("mission")
def bench_mission_cmd(
    vines: Annotated[int, typer.Option("--vines", help="Procedural vines (seeds S+1 ... S+N).")] = 10,
    seed: Annotated[int, typer.Option("--seed", help="Seed.")] = 0,
    baseline: Annotated[bool, typer.Option("--baseline/--no-baseline", help="Also run the thesis' way.")] = True,
    workers: Annotated[int, typer.Option("--workers", help="Missions side by side (compute times then include "
                                         "the contention).")] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    segmenter: SegmenterOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Whole-vine missions with thesis-level perception noise, against the thesis' way (back to detect)."""
    from bench.mission import bench_mission

    cfg = _load(config, segmenter=segmenter)
    if vines < 1 or workers < 1:
        raise _fail(f"--vines and --workers: expected at least 1, got {vines} and {workers}")
    res = bench_mission(vines=vines, seed=seed, config=cfg, baseline=baseline, workers=workers)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@app.command()
def campaign(
    missions: Annotated[int, typer.Option("--missions", help="Missions to run.")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the vines, the faults and the operator's actions.")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="Missions side by side (processes).")] = 1,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    config: ConfigOpt = None,
) -> None:
    """A fault campaign: seeded small missions on procedural vines, each with a random mix of faults and operator
    stops and pauses, checking that every one ends safe (completed, with misses, or safely stopped; shears open; arm at
    rest and out of the canopy unless an e-stop holds it; no collision, no limit violation, no traceback; the log
    parses and agrees with the summary). Exit 1 when a mission broke an invariant (its seed and faults are listed)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from bench.campaign import campaign as run_campaign

    cfg = _load(config)
    if missions < 1 or workers < 1:
        raise _fail(f"--missions and --workers: expected at least 1, got {missions} and {workers}")
    with Progress(TextColumn("campaign"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[broken]} broken"), console=err_console, transient=True,
                  disable=not err_console.is_terminal) as bar:
        task = bar.add_task("campaign", total=missions, broken=0)
        broken = [0]

        def done(result: dict) -> None:
            broken[0] += bool(result["broken"])
            bar.update(task, advance=1, broken=broken[0])

        res = run_campaign(missions, seed=seed, workers=workers, config=cfg, on_done=done)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))
    if res["broken"]:
        raise typer.Exit(1)


@bench_app.command("planning")
def bench_planning_cmd(
    cases: Annotated[int, typer.Option("--cases", help="Cut targets to plan.")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the vines and base placements.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
    execute: Annotated[bool, typer.Option("--execute/--no-execute", help="Also run each plan on the fake referee.")] = True,
    config: ConfigOpt = None,
) -> None:
    """plan_to_cut on ground-truth cut targets of procedural vines (half on spurs and arms near the cordon)."""
    from bench.planning import bench_planning

    cfg = _load(config)
    if cases < 2:
        raise _fail(f"--cases: expected at least 2, got {cases}")
    res = bench_planning(cases=cases, seed=seed, execute=execute, robot_cfg=cfg.robot, planning_cfg=cfg.planning)
    typer.echo(json.dumps(res) if json_out else "\n".join(f"{k}: {v}" for k, v in res.items()))


@ros_app.command("run", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def ros_run(
    ctx: typer.Context,
    config: Annotated[Path, typer.Option("--config", "-c", help="Robot config with a ros2 section (config/robot.yaml).")],
    report: Annotated[Path | None, typer.Option("--report", help="Directory for the event log and summary.")] = None,
    segmenter: Annotated[str | None, typer.Option("--segmenter", help="model:FILE (an organ network of vineprune seg "
                                                  "train); oracle only on the simulated robot. Default: the config's "
                                                  "perception.segmenter.source.")] = None,
) -> None:
    """Run the mission tree on the real Gen3, shears and D405 through ROS 2 (start/pause/resume/stop services).

    ROS arguments go after --ros-args as for any ROS 2 node: parameters (-p arm.trajectory_topic:=/x, --params-file
    FILE: the ros2 config keys, over the robot YAML's), remappings and the namespace (-r __ns:=/robot1),
    use_sim_time. `vineprune ros params` lists the parameters."""
    from hardware.ros2.parameters import parameter_overrides
    from mission.config import ConfigError
    from mission.report import ReportDirError
    from mission.ros_mission import load_robot_config, run_ros_mission

    ros_args = _ros_args(ctx.args)
    if segmenter is not None and not (segmenter == "oracle" or (segmenter.startswith("model:") and len(segmenter) > 6)):
        raise _fail(f"--segmenter: expected oracle or model:FILE, got {segmenter!r}")
    try:
        cfg, ros_cfg = load_robot_config(config)
        overrides = parameter_overrides(ros_args, ros_cfg)
        if overrides:
            cfg, ros_cfg = load_robot_config(config, overrides)
        if segmenter is not None:
            cfg.perception.segmenter = cfg.perception.segmenter.model_copy(update={"source": segmenter})
    except (ConfigError, ValueError) as e:
        raise _fail(str(e)) from None
    if report is not None:
        _prepare_report(report)
    try:
        summary = run_ros_mission(cfg, ros_cfg, report_dir=report, ros_args=ros_args)
    except (ConfigError, ReportDirError) as e:  # found before the arm moves (the segmenter, the report)
        raise _fail(str(e)) from None
    _exit_with(summary.get("outcome", "failed"), summary.get("reason", ""))


def _ros_args(extra: list[str]) -> list[str]:
    """The command line's ROS arguments (from ``--ros-args`` on); anything else left over is bad input."""
    if not extra:
        return []
    if extra[0] != "--ros-args":
        raise _fail(f"unexpected argument {extra[0]!r} (ROS arguments go after --ros-args)")
    return list(extra)


@ros_app.command("params")
def ros_params(
    config: Annotated[Path | None, typer.Option("--config", "-c", help="Robot config with a ros2 section.")] = None,
) -> None:
    """List the node's ROS parameters (the ros2 config keys) with the values a config gives them."""
    from hardware.ros2.parameters import leaves
    from mission.config import ConfigError
    from mission.ros_mission import load_robot_config

    try:
        _, ros_cfg = load_robot_config(config)
    except ConfigError as e:
        raise _fail(str(e)) from None
    for name, value in leaves(ros_cfg).items():
        typer.echo(f"{name}: {json.dumps(value)}")


# ---------------------------------------------------------------------------------------------- config / robot
@config_app.command("defaults")
def config_defaults() -> None:
    """Print every parameter with its default and unit (the content of config/default.yaml)."""
    from mission.config import commented_defaults

    sys.stdout.write(commented_defaults())


@config_app.command("check")
def config_check(path: Annotated[Path, typer.Argument(help="YAML config file.")]) -> None:
    """Validate a config file and the vine it gives (sim.vine, or the procedural vine of sim.seed); errors name the
    key and the expected type or range."""
    from sim_hw.vine import VineError
    from sim_hw.vine_yaml import load_vine

    cfg = _load(path)
    try:
        load_vine(cfg.sim.vine, cfg.sim.seed, cfg.sim.procedural)
    except VineError as e:
        raise _fail(f"{path}: {'sim.vine: ' if cfg.sim.vine else ''}{e}") from None
    console.print(f"{path}: ok")


@robot_app.command("urdf")
def robot_urdf(config: ConfigOpt = None,
               out: Annotated[Path | None, typer.Option("--out", help="Write to this file (default: stdout).")] = None) -> None:
    """The Gen3 + shears + D405 URDF for the configured tool and hand-eye transform."""
    from planning.gen3_urdf import gen3_urdf
    from planning.robot_model import tool_spec_from_config

    cfg = _load(config)
    text = gen3_urdf(tool_spec_from_config(cfg.robot))
    if out:
        out.write_text(text)
        console.print(f"wrote {out}")
    else:
        sys.stdout.write(text)


def main() -> None:
    try:
        app()
    except HardwareError as e:  # pragma: no cover - reported as a one-line reason
        err_console.print(f"[bold red]hardware error:[/] {e}")
        sys.exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()
