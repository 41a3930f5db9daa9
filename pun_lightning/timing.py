"""``Stopwatch``: seconds spent per named phase, accumulated over a run."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator


class Stopwatch:
    """Accumulates wall-clock seconds per phase: ``with watch("render"): ...``; ``watch.seconds["render"]``.

    Phases named at construction start at 0 (so reports list them even when unused); others are
    added on first use.
    """

    def __init__(self, *phases: str):
        self.seconds: dict[str, float] = dict.fromkeys(phases, 0.0)

    @contextlib.contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[phase] = self.seconds.get(phase, 0.0) + time.perf_counter() - start

    def __getitem__(self, phase: str) -> float:
        return self.seconds.get(phase, 0.0)

    def reset(self) -> None:
        self.seconds = dict.fromkeys(self.seconds, 0.0)
