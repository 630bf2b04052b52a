"""A corpus run's progress on standard error.

On a terminal, one line rewritten in place every second. Into a file (the log of a long
`egoloc paper` run, or a batch job's captured stderr), a whole line every `line_every_s` seconds
instead: carriage returns would pile up into one unreadable line, and a line a second would
bury the log.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["LINE_EVERY_S", "RunProgress"]

LINE_EVERY_S = 60.0


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or a bare stream
        return False


class RunProgress:
    """enabled: True, False, or None (only on a terminal)."""

    def __init__(
        self,
        enabled: bool | None,
        summary: Any,
        trials: int,
        *,
        stream: TextIO | None = None,
        line_every_s: float = LINE_EVERY_S,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.terminal = _is_terminal(self.stream)
        self.enabled = self.terminal if enabled is None else bool(enabled)
        self.every_s = 1.0 if self.terminal else line_every_s
        self.summary = summary
        self.trials = trials
        self.start = time.perf_counter()
        self.last = self.start

    def text(self, now: float) -> str:
        s = self.summary
        finished = s.clip_trials_done + s.clip_trials_skipped
        return (
            f"[{now - self.start:6.1f}s] {s.clips} clips listed, motion {s.motion.clips} computed"
            f" + {s.motion_reused} reused; {finished} of {s.clips * self.trials} clip-trials"
            f" finished ({s.clip_trials_skipped} before this run, {s.failed} failed);"
            f" {s.calls} VLM calls, ${s.usd:.2f}"
        )

    def maybe_print(self, *, force: bool = False) -> None:
        now = time.perf_counter()
        if not self.enabled or (not force and now - self.last < self.every_s):
            return
        self.last = now
        if self.terminal:
            print("\r" + self.text(now), end="", file=self.stream, flush=True)
        else:
            print(self.text(now), file=self.stream, flush=True)

    def done(self) -> None:
        if self.enabled:
            self.maybe_print(force=True)
            if self.terminal:
                print(file=self.stream)
