"""The segmenter a mission, an evaluation or a benchmark runs, from ``perception.segmenter``.

``oracle`` is the simulator's: the caller passes how to build it (the simulated robot only: it needs the true
labels). ``model:FILE`` is the organ network of a checkpoint, loaded once per process and path; a checkpoint that
cannot be used is a ``ConfigError`` naming the key, raised before anything moves.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

from mission.config import ConfigError
from perception.config import SegmenterConfig
from perception.segmenter import Segmenter


@lru_cache(maxsize=4)
def _network(path: str, score_threshold: float, device: str, threads: int | None) -> Segmenter:
    from perception.network.checkpoint import CheckpointError
    from perception.network.segmenter import NetworkSegmenter
    from perception.network.training import resolve_device

    try:
        resolved = resolve_device(device)
    except ValueError as e:
        raise ConfigError(f"perception.segmenter.{e}") from None
    try:
        return NetworkSegmenter(path, score_threshold, resolved, threads)
    except CheckpointError as e:
        raise ConfigError(f"perception.segmenter.source: {e}") from None


def network_segmenter(cfg: SegmenterConfig) -> Segmenter | None:
    """The network segmenter of ``cfg`` (None when it names the oracle)."""
    path = cfg.model_path
    return None if path is None else _network(path, cfg.score_threshold, cfg.device, cfg.threads)


def choose_segmenter(cfg: SegmenterConfig, oracle: Callable[[], Segmenter]) -> Segmenter:
    """The network of ``cfg``, or ``oracle()`` when it names the oracle."""
    return network_segmenter(cfg) or oracle()
