"""A live one-line progress display on stderr, redrawn at most every `min_interval` seconds.

Disabled when the stream is not a TTY (logs and CI stay clean) or when asked.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from .accounting import Accounting

__all__ = ["ProgressDisplay"]


class ProgressDisplay:
    def __init__(
        self,
        accounting: Accounting,
        *,
        enabled: bool | None = None,
        stream: TextIO | None = None,
        min_interval: float = 0.25,
        label: str = "vlm",
    ) -> None:
        self.accounting = accounting
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.min_interval = min_interval
        self.label = label
        self._started = time.monotonic()  # wall time: this is for people, not for the limiter
        self._last_draw = -float("inf")
        self._width = 0
        self.draws = 0

    def line(self) -> str:
        total = self.accounting.total()
        elapsed = max(1e-9, time.monotonic() - self._started)
        expected = self.accounting.expected or total.submitted
        return (
            f"[{self.label}] {total.completed}/{expected} done | {total.requests} reqs "
            f"({total.requests / elapsed:.1f}/s) | hits {total.cache_hits} | retries "
            f"{total.retries} | errors {total.errors} | ${total.usd:.4f}"
        )

    def update(self, *, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last_draw < self.min_interval:
            return
        self._last_draw = now
        text = self.line()
        pad = max(0, self._width - len(text))
        self._width = len(text)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()
        self.draws += 1

    def finish(self, *, summary: bool = True) -> None:
        if not self.enabled:
            return
        self.update(force=True)
        self.stream.write("\n")
        if summary:
            self.stream.write(self.accounting.summary_table() + "\n")
        self.stream.flush()
