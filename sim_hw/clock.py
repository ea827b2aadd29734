"""The simulated clock: robot time advances in fixed steps, and every fake steps with it."""

from __future__ import annotations

import time
from collections.abc import Callable

from hardware.interfaces import Clock


class SimClock(Clock):
    """Simulated robot time. ``advance(dt)`` moves time forward in steps of ``step_s`` and calls every
    registered stepper with the new time. Faster than real time unless ``realtime`` is set, in which
    case ``advance`` sleeps so robot time tracks wall time."""

    def __init__(self, step_s: float = 0.01, realtime: bool = False) -> None:
        if not step_s > 0:
            raise ValueError(f"step_s: must be positive, got {step_s}")
        self.step_s = step_s
        self.realtime = realtime
        self._t = 0.0
        self._steps = 0
        self._steppers: list[Callable[[float], None]] = []
        self._wall0 = time.monotonic()

    def now(self) -> float:
        return self._t

    def add_stepper(self, fn: Callable[[float], None]) -> None:
        self._steppers.append(fn)

    def advance(self, dt: float) -> None:
        if dt < 0:
            raise ValueError(f"dt: cannot go back in time ({dt})")
        n = max(1, int(round(dt / self.step_s))) if dt > 0 else 0
        for _ in range(n):
            self._steps += 1
            self._t = self._steps * self.step_s
            for fn in self._steppers:
                fn(self._t)
        if self.realtime:
            lag = self._t - (time.monotonic() - self._wall0)
            if lag > 0:
                time.sleep(lag)
