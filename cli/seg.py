"""``vineprune seg``: train, evaluate and run the organ segmentation network."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

seg_app = typer.Typer(help="The organ segmentation network (Mask R-CNN): train, evaluate, run on an image.",
                      no_args_is_help=True)

DeviceOpt = Annotated[str, typer.Option("--device", help="auto (cuda when torch sees a GPU), cpu or cuda.")]


def _fail(msg: str, code: int = 2) -> typer.Exit:
    from cli.main import _fail as fail

    return fail(msg, code)


def _device(device: str) -> str:
    from perception.network.training import resolve_device

    try:
        return resolve_device(device)
    except ValueError as e:
        raise _fail(f"--{e}") from None


def _checkpoint(model: Path, device: str):
    from perception.network.checkpoint import CheckpointError, load_checkpoint

    try:
        return load_checkpoint(model, device=device)
    except CheckpointError as e:
        raise _fail(f"--model: {e}") from None


def _bar(what: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from cli.main import err_console

    return Progress(TextColumn(what), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=err_console, transient=True,
                    disable=not err_console.is_terminal)


@seg_app.command("train")
def seg_train(
    data: Annotated[Path, typer.Option("--data", help="COCO folder to train on (annotations.json and its images).")],
    out: Annotated[Path, typer.Option("--out", help="The checkpoint to write (and, with --resume, to continue).")],
    val: Annotated[Path | None, typer.Option("--val", help="COCO folder to evaluate the network on at the end.")] = None,
    arch: Annotated[str, typer.Option("--arch", help="mobilenet_v3_fpn (the CPU configuration) or resnet50_fpn "
                                      "(the thesis' network).")] = "mobilenet_v3_fpn",
    steps: Annotated[int | None, typer.Option("--steps", help="Optimiser steps (default 3000; with --resume, the "
                                              "checkpoint's: more continues it further).")] = None,
    batch: Annotated[int, typer.Option("--batch", help="Images a step.")] = 2,
    lr: Annotated[float, typer.Option("--lr", help="Peak learning rate (AdamW).")] = 1e-3,
    min_size: Annotated[int, typer.Option("--min-size", help="Input's shorter side (px).")] = 288,
    max_size: Annotated[int, typer.Option("--max-size", help="Input's longer side at most (px).")] = 512,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the weights, the data order and the augmentation.")] = 0,
    threads: Annotated[int | None, typer.Option("--threads", help="Torch threads (default: torch's).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the checkpoint at --out.")] = False,
    device: DeviceOpt = "auto",
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
) -> None:
    """Train the network from scratch (no pretrained weights) on a COCO folder; Ctrl-C saves a checkpoint that
    --resume continues."""
    from perception.network.checkpoint import CheckpointError
    from perception.network.coco import CocoError, read_coco
    from perception.network.evaluation import evaluate
    from perception.network.model import ModelSpec
    from perception.network.training import TrainOptions, saved_steps, train

    dev = _device(device)
    if out.exists() and not resume:
        raise _fail(f"--out: {out} exists (--resume continues it; or give another file)")
    if resume and not out.exists():
        raise _fail(f"--out: no checkpoint {out} to resume")
    if not out.parent.is_dir():
        raise _fail(f"--out: no such directory {str(out.parent)!r}")
    options_of = {"arch": "--arch", "min_size, max_size": "--min-size, --max-size", "steps": "--steps",
                  "batch_size": "--batch", "lr": "--lr", "threads": "--threads"}
    try:
        spec = ModelSpec(arch=arch, min_size=min_size, max_size=max_size)
        if steps is None:
            steps = saved_steps(out) if resume else 3000
        options = TrainOptions(steps=steps, batch_size=batch, lr=lr, seed=seed, threads=threads, device=dev)
        if val is not None:
            read_coco(val, spec.classes)  # found now, not after the training
    except CheckpointError as e:
        raise _fail(f"--out: {e}") from None
    except CocoError as e:
        raise _fail(f"--val: {e}") from None
    except ValueError as e:
        field, _, why = str(e).partition(":")
        raise _fail(f"{options_of.get(field, field)}:{why}") from None
    with _bar("seg train") as bar:
        task = bar.add_task("train", total=steps, info="")

        def progress(step: int, total: int, losses: dict) -> None:
            bar.update(task, completed=step, info=f"loss {losses['loss']:.3f}")

        try:
            result = train(data, out, spec, options, resume=resume, progress=progress)
        except (CocoError, CheckpointError, FloatingPointError, ValueError) as e:
            raise _fail(str(e)) from None
        except KeyboardInterrupt:
            raise _fail(f"interrupted: the checkpoint {out} is saved; --resume continues it", 130) from None
    if val is not None:
        try:
            result["val"] = evaluate(_checkpoint(out, dev), val, device=dev)
        except CocoError as e:
            raise _fail(f"--val: {e}") from None
    typer.echo(json.dumps(result) if json_out else "\n".join(f"{k}: {v}" for k, v in result.items() if k != "history_last"))


@seg_app.command("eval")
def seg_eval(
    data: Annotated[Path, typer.Option("--data", help="COCO folder to evaluate on.")],
    model: Annotated[Path, typer.Option("--model", help="A checkpoint of vineprune seg train.")],
    score: Annotated[float, typer.Option("--score", help="Confidence of a counted detection (organ figures).")] = 0.7,
    iou: Annotated[float, typer.Option("--iou", help="Mask IoU of a found organ (organ figures).")] = 0.5,
    limit: Annotated[int | None, typer.Option("--limit", help="Only the first N images.")] = None,
    device: DeviceOpt = "auto",
    json_out: Annotated[bool, typer.Option("--json", help="One JSON line.")] = False,
) -> None:
    """COCO mask and box AP (pycocotools) and the thesis' organ recall, precision and F1 at IoU 0.5 and confidence
    0.7, overall and per class."""
    from perception.network.coco import CocoError
    from perception.network.evaluation import evaluate

    if not 0.0 <= score <= 1.0:
        raise _fail(f"--score: expected a confidence in [0, 1], got {score}")
    if not 0.0 < iou <= 1.0:
        raise _fail(f"--iou: expected an IoU in (0, 1], got {iou}")
    if limit is not None and limit < 1:
        raise _fail(f"--limit: expected at least 1, got {limit}")
    dev = _device(device)
    ck = _checkpoint(model, dev)
    with _bar("seg eval") as bar:
        task = bar.add_task("eval", total=None, info="images")
        try:
            res = evaluate(ck, data, score, iou, limit, dev, progress=lambda n, total: bar.update(task, completed=n, total=total))
        except CocoError as e:
            raise _fail(f"--data: {e}") from None
    if json_out:
        typer.echo(json.dumps(res))
        return
    typer.echo(f"{res['images']} images, {res['arch']} at {res['input'][0]} px, {res['frame_s_median']} s a frame")
    typer.echo(f"mask AP {res['mask_ap']:.3f} (AP50 {res['mask_ap50']:.3f}), "
               f"box AP {res['box_ap']:.3f} (AP50 {res['box_ap50']:.3f})")
    typer.echo(f"organs at IoU {iou}, confidence {score}:")
    typer.echo(f"  {'class':<8} {'recall':>7} {'precision':>9} {'F1':>6} {'organs':>7} {'mask AP':>8}")
    rows = [("all", res["organs"], None), *((c, v, res["mask_ap_per_class"].get(c)) for c, v in res["organs_per_class"].items())]

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    for name, r, ap in rows:
        typer.echo(f"  {name:<8} {f(r['recall']):>7} {f(r['precision']):>9} {f(r['f1']):>6} {r['organs']:>7} {f(ap):>8}")


@seg_app.command("infer")
def seg_infer(
    model: Annotated[Path, typer.Option("--model", help="A checkpoint of vineprune seg train.")],
    image: Annotated[Path, typer.Option("--image", help="Colour image (PNG, JPEG).")],
    out: Annotated[Path, typer.Option("--out", help="Directory for overlay.png, instances.png, instances.json.")],
    depth: Annotated[Path | None, typer.Option("--depth", help="Aligned depth PNG (mm): checked against the image; the "
                                               "RGB network does not use it.")] = None,
    score: Annotated[float, typer.Option("--score", help="Confidence of a kept detection.")] = 0.7,
    device: DeviceOpt = "auto",
) -> None:
    """Segment one image and write what a person can look at: the overlay, the instance masks and their list."""
    import numpy as np
    from PIL import Image, UnidentifiedImageError

    from perception.network.checkpoint import CheckpointError
    from perception.network.coco import CocoError, load_image
    from perception.network.overlay import write_inference
    from perception.network.segmenter import NetworkSegmenter
    from perception.types import CameraIntrinsics, RGBDFrame

    if not 0.0 <= score <= 1.0:
        raise _fail(f"--score: expected a confidence in [0, 1], got {score}")
    if out.exists() and not out.is_dir():
        raise _fail(f"--out: {out} exists and is not a directory")
    try:
        rgb = load_image(image)
    except CocoError as e:
        raise _fail(f"--image: {e}") from None
    h, w = rgb.shape[:2]
    depth_m = np.zeros((h, w), np.float32)
    if depth is not None:
        try:
            with Image.open(depth) as d:
                depth_m = np.asarray(d, dtype=np.float32) / 1000.0
        except (FileNotFoundError, UnidentifiedImageError, OSError) as e:
            raise _fail(f"--depth: {depth}: not a readable image ({type(e).__name__})") from None
        if depth_m.shape != (h, w):
            raise _fail(f"--depth: {depth_m.shape[1]}x{depth_m.shape[0]} px, the image is {w}x{h}")
    dev = _device(device)
    try:
        seg = NetworkSegmenter(model, score, dev)
    except CheckpointError as e:
        raise _fail(f"--model: {e}") from None
    frame = RGBDFrame(rgb, depth_m, CameraIntrinsics.from_hfov(w, h, 87.0), np.eye(4), 0.0)
    summary = write_inference(out, rgb, seg.segment(frame))
    counts = ", ".join(f"{n} {c}" for c, n in summary["per_class"].items() if n)
    typer.echo(f"{len(summary['instances'])} instances ({counts or 'none'}) at confidence {score}: {out}/overlay.png")
