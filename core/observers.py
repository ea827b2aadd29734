"""Observer points: where a diagnostic or a test is shown what a function computed, without replacing the function.

An ``Observers`` registry sits beside the code it observes (a module or an instance); the code calls it with what it
has computed after computing it, and registered callbacks must not change it. With nothing registered a call costs
one truth test. Registries: ``planning.tasks`` (every planning task), ``planning.scene`` (``seen_past``),
``perception.rules`` (the mask-width vigour read), ``sim_hw.world.SimWorld`` (the referee's collisions),
``behaviours.base.MissionServices.region_ends`` (each region's end: the report's region pictures)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Generic, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


class Observers(Generic[F]):
    """Callbacks of one kind, called in the order they were added."""

    def __init__(self) -> None:
        self._callbacks: list[F] = []

    def add(self, observer: F) -> None:
        """Call ``observer`` from now on."""
        self._callbacks.append(observer)

    def remove(self, observer: F) -> None:
        """Stop calling ``observer``; ValueError when it is not registered."""
        self._callbacks.remove(observer)

    @contextmanager
    def observing(self, observer: F) -> Iterator[F]:
        """``observer`` registered for the ``with`` block, taken out however the block ends."""
        self.add(observer)
        try:
            yield observer
        finally:
            self.remove(observer)

    def notify(self, *args: Any) -> None:
        """Call every registered observer with ``args`` (a copy of the list: an observer may remove itself)."""
        for observer in tuple(self._callbacks):
            observer(*args)

    def __len__(self) -> int:
        return len(self._callbacks)
