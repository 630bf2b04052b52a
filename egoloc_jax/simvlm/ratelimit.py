"""Requests-per-minute and tokens-per-minute limits over sliding 60 s windows, as a provider applies.

Only admitted requests fill the windows (a 429 costs nothing). The `x-ratelimit-*` headers follow
OpenAI's: limits, what remains after this request, and the time until the window is fully replenished
(durations written like "1s", "120ms", "6m0s").
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["LimitDecision", "SlidingWindowLimiter", "format_duration"]


def format_duration(seconds: float) -> str:
    """OpenAI's way of writing a reset time: 120ms, 1.5s, 6m0s."""
    seconds = max(0.0, seconds)
    if seconds < 1.0:
        return f"{round(seconds * 1000)}ms"
    if seconds < 60.0:
        return f"{seconds:.3f}".rstrip("0").rstrip(".") + "s"
    minutes = int(seconds // 60)
    return f"{minutes}m{round(seconds - 60 * minutes)}s"


@dataclass(frozen=True)
class LimitDecision:
    allowed: bool
    reason: str | None  # "requests", "tokens" or "too_large" when refused
    retry_after_s: float
    limit_requests: int
    remaining_requests: int
    reset_requests_s: float
    limit_tokens: int
    remaining_tokens: int
    reset_tokens_s: float

    def headers(self) -> dict[str, str]:
        out: dict[str, str] = {}
        if self.limit_requests:
            out["x-ratelimit-limit-requests"] = str(self.limit_requests)
            out["x-ratelimit-remaining-requests"] = str(max(0, self.remaining_requests))
            out["x-ratelimit-reset-requests"] = format_duration(self.reset_requests_s)
        if self.limit_tokens:
            out["x-ratelimit-limit-tokens"] = str(self.limit_tokens)
            out["x-ratelimit-remaining-tokens"] = str(max(0, self.remaining_tokens))
            out["x-ratelimit-reset-tokens"] = format_duration(self.reset_tokens_s)
        if not self.allowed:
            out["retry-after"] = str(max(1, math.ceil(self.retry_after_s)))
            out["retry-after-ms"] = str(max(1, math.ceil(self.retry_after_s * 1000)))
        return out


class SlidingWindowLimiter:
    """RPM and TPM over the last `window_s` seconds; 0 means no limit."""

    def __init__(
        self,
        rpm: int = 0,
        tpm: int = 0,
        *,
        window_s: float = 60.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.rpm = rpm
        self.tpm = tpm
        self.window_s = window_s
        self._clock = clock
        self._entries: deque[tuple[float, int]] = deque()
        self._tokens = 0

    def _prune(self, now: float) -> None:
        while self._entries and self._entries[0][0] <= now - self.window_s:
            _, tok = self._entries.popleft()
            self._tokens -= tok

    def _decision(
        self, now: float, allowed: bool, reason: str | None, retry: float
    ) -> LimitDecision:
        newest = self._entries[-1][0] if self._entries else now
        reset = max(0.0, newest + self.window_s - now) if self._entries else 0.0
        return LimitDecision(
            allowed=allowed,
            reason=reason,
            retry_after_s=retry,
            limit_requests=self.rpm,
            remaining_requests=self.rpm - len(self._entries),
            reset_requests_s=reset,
            limit_tokens=self.tpm,
            remaining_tokens=self.tpm - self._tokens,
            reset_tokens_s=reset,
        )

    def peek(self) -> LimitDecision:
        """The current state, for the headers of a response that was not admitted or refused."""
        now = self._clock()
        self._prune(now)
        return self._decision(now, True, None, 0.0)

    def acquire(self, tokens: int) -> LimitDecision:
        """Admit a request of `tokens` now, or refuse it and say when to retry."""
        now = self._clock()
        self._prune(now)
        if self.rpm and len(self._entries) + 1 > self.rpm:
            retry = self._entries[0][0] + self.window_s - now
            return self._decision(now, False, "requests", retry)
        if self.tpm:
            if tokens > self.tpm:
                return self._decision(now, False, "too_large", self.window_s)
            excess = self._tokens + tokens - self.tpm
            if excess > 0:
                freed = 0
                retry = self.window_s
                for t, tok in self._entries:
                    freed += tok
                    if freed >= excess:
                        retry = t + self.window_s - now
                        break
                return self._decision(now, False, "tokens", retry)
        if self.rpm or self.tpm:
            self._entries.append((now, tokens))
            self._tokens += tokens
        return self._decision(now, True, None, 0.0)
