"""Training the organ network from scratch on a COCO folder (``vineprune seg train``).

AdamW with a linear warm-up and a cosine decay over ``steps`` to 5 % of the peak rate, gradients clipped to a norm
of 10, batches drawn in a seeded order (a permutation of the images per epoch), augmentation decided by the seed,
the epoch and the index (``coco.CocoOrgans``): the same command on the same data and seed trains the same network
on one thread count. Every ``save_every`` steps, at the end and on Ctrl-C (at the end of the step under way) the
checkpoint is written whole (``checkpoint``), with the options, the optimiser, the schedule, the step, torch's
random state and the loss history, so ``resume`` continues where it stopped, as if never stopped.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch

from perception.network.checkpoint import CheckpointError, read_checkpoint, save_checkpoint
from perception.network.coco import CocoOrgans, read_coco
from perception.network.model import ModelSpec, build_model


@dataclass(frozen=True)
class TrainOptions:
    """How to train: ``steps`` optimiser steps of ``batch_size`` images, peak learning rate ``lr`` after
    ``warmup_steps``, AdamW's ``weight_decay``, the ``seed`` of the initial weights and the data order, a checkpoint
    every ``save_every`` steps, ``threads`` torch threads (None: torch's default), ``device`` (cpu, cuda)."""

    steps: int = 3000
    batch_size: int = 2
    lr: float = 1e-3
    warmup_steps: int = 200
    weight_decay: float = 1e-4
    seed: int = 0
    save_every: int = 200
    threads: int | None = None
    device: str = "cpu"

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "save_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}: expected at least 1, got {getattr(self, name)}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"threads: expected at least 1, got {self.threads}")
        if not self.lr > 0.0:
            raise ValueError(f"lr: expected a positive learning rate, got {self.lr}")
        if self.warmup_steps < 0:
            raise ValueError(f"warmup_steps: expected 0 or more, got {self.warmup_steps}")


def resolve_device(device: str) -> str:
    """``auto``: cuda when torch sees a GPU, else cpu; cpu and cuda as given (cuda refused when none is there)."""
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device not in ("cpu", "cuda"):
        raise ValueError(f"device: expected auto, cpu or cuda, got {device!r}")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device: cuda asked for, but torch sees no GPU here")
    return device


def _schedule(options: TrainOptions) -> Callable[[int], float]:
    def factor(step: int) -> float:
        if step < options.warmup_steps:
            return (step + 1) / (options.warmup_steps + 1)
        span = max(options.steps - options.warmup_steps, 1)
        return 0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * min(step - options.warmup_steps, span) / span))
    return factor


def _batches(n: int, batch: int, seed: int, start_step: int):
    """(epoch, indices) of every step from ``start_step`` on: the images in a seeded permutation per epoch."""
    per_epoch = max(n // batch, 1)
    step = start_step
    while True:
        epoch, k = divmod(step, per_epoch)
        order = np.random.default_rng([seed, epoch]).permutation(n)
        yield epoch, [int(i) for i in order[k * batch:(k + 1) * batch]] or [int(order[0])]
        step += 1


def _restore(out: Path, options: TrainOptions) -> tuple[dict[str, Any], ModelSpec, TrainOptions]:
    """The training state, spec and options of the checkpoint ``out``, with ``options``' steps, threads and device."""
    state = read_checkpoint(out)
    missing = [k for k in ("options", "optimizer", "scheduler", "step", "torch_rng") if k not in state]
    if missing:
        raise CheckpointError(f"{out}: holds no training state to resume ({', '.join(missing)} missing)")
    try:
        saved = TrainOptions(**state["options"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{out}: options: {e}") from None
    spec = ModelSpec.from_json(state["spec"])
    return state, spec, replace(saved, steps=options.steps, threads=options.threads, device=options.device)


def _step(model: torch.nn.Module, batch: list, device: str, optimiser: torch.optim.Optimizer,
          scheduler: torch.optim.lr_scheduler.LRScheduler, params: list, step: int) -> dict[str, float]:
    """One optimiser step on ``batch`` ((image, target) pairs); the losses."""
    images = [im.to(device) for im, _ in batch]
    targets = [{k: v.to(device) for k, v in t.items()} for _, t in batch]
    loss_dict = model(images, targets)
    loss = cast(torch.Tensor, sum(loss_dict.values()))  # summed in the dict's order: the same rounding every run
    if not torch.isfinite(loss):
        raise FloatingPointError(f"step {step}: the loss is {float(loss)} (lower --lr)")
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(params, 10.0)
    optimiser.step()
    scheduler.step()
    return {k: float(v.detach()) for k, v in loss_dict.items()} | {"loss": float(loss.detach())}


def saved_steps(path: str | Path) -> int:
    """The steps the training checkpoint at ``path`` was asked to reach."""
    options = read_checkpoint(path).get("options")
    if not isinstance(options, dict) or "steps" not in options:
        raise CheckpointError(f"{path}: holds no training state to resume (options missing)")
    return int(options["steps"])


def train(data_dir: str | Path, out: str | Path, spec: ModelSpec, options: TrainOptions, resume: bool = False,
          progress: Callable[[int, int, dict[str, float]], None] | None = None) -> dict[str, Any]:
    """Train ``spec`` on the COCO folder ``data_dir`` and write the checkpoint ``out``; return a summary (steps,
    the last losses, seconds). ``resume``: continue the checkpoint at ``out`` with its own spec and options, but for
    ``options.steps`` (``saved_steps`` gives the checkpoint's; more stretches the schedule from where it is),
    ``threads`` and ``device``; a checkpoint already at its steps returns at once. ``progress(step, steps, losses)`` is called after
    every step."""
    out = Path(out)
    state: dict[str, Any] = {}
    if resume:
        state, spec, options = _restore(out, options)
    device = resolve_device(options.device)
    if options.threads:
        torch.set_num_threads(options.threads)
    if state and int(state["step"]) >= options.steps:
        return {"steps": int(state["step"]), "loss": None, "history_last": (state.get("history") or [None])[-1],
                "seconds": 0.0, "out": str(out), "spec": spec.to_json(), "device": device}
    data = CocoOrgans(read_coco(data_dir, spec.classes), augment=True, augment_seed=options.seed)
    if len(data) == 0:
        raise ValueError(f"{data_dir}: the dataset has no images")
    torch.manual_seed(options.seed)
    model = build_model(spec).to(device)
    params = [p for p in model.parameters() if p.requires_grad]
    optimiser = torch.optim.AdamW(params, lr=options.lr, weight_decay=options.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimiser, _schedule(options))
    step = 0
    history: list[dict[str, float]] = []
    if state:
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        step = int(state["step"])
        history = list(state.get("history", []))
        torch.set_rng_state(state["torch_rng"])

    def save() -> None:
        save_checkpoint(out, model, spec, options=asdict(options), optimizer=optimiser.state_dict(),
                        scheduler=scheduler.state_dict(), step=step, history=history, torch_rng=torch.get_rng_state())

    interrupted = threading.Event()  # Ctrl-C ends the step under way first: the checkpoint is at a step boundary
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, lambda *_: interrupted.set())
    model.train()
    t0 = time.perf_counter()
    losses: dict[str, float] = {}
    window: list[dict[str, float]] = []
    batches = _batches(len(data), options.batch_size, options.seed, step)
    try:
        while step < options.steps:
            epoch, idx = next(batches)
            data.epoch = epoch
            losses = _step(model, [data[i] for i in idx], device, optimiser, scheduler, params, step)
            step += 1
            window.append(losses)
            if step % 20 == 0 or step == options.steps:
                history.append({"step": step, **{k: float(np.mean([w[k] for w in window])) for k in losses}})
                window = []
            if progress is not None:
                progress(step, options.steps, losses)
            if step % options.save_every == 0:
                save()
            if interrupted.is_set():
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        save()
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    save()
    return {"steps": step, "loss": losses.get("loss"), "history_last": history[-1] if history else None,
            "seconds": round(time.perf_counter() - t0, 1), "out": str(out), "spec": spec.to_json(), "device": device}
