"""What to retry, and how long to wait: capped, jittered exponential backoff that honours the
server's `retry-after-ms` and `Retry-After` (seconds or an HTTP date)."""

from __future__ import annotations

import email.utils
import math
import random
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

__all__ = [
    "RETRYABLE_STATUSES",
    "RetryPolicy",
    "is_retryable_status",
    "parse_duration",
    "parse_retry_after",
]

# 408 request timeout, 409 conflict (OpenAI uses it for transient lock contention), 429 rate
# limited, and every 5xx. Anything else (400, 401, 403, 404, 422) will fail again the same way.
RETRYABLE_STATUSES = frozenset({408, 409, 429})


def is_retryable_status(status: int) -> bool:
    return status in RETRYABLE_STATUSES or 500 <= status <= 599


@dataclass(frozen=True)
class RetryPolicy:
    """Attempt cap and backoff shape.

    The n-th retry waits a uniform draw in [(1 - jitter) * d, d] with
    d = min(max_delay, base_delay * multiplier ** (n - 1)), unless the server named a wait, which
    is then honoured (plus up to `jitter * 10 %` more, so that clients told the same moment do not
    return together). A server wait longer than `max_retry_after` ends the request instead.
    """

    max_attempts: int = 6
    base_delay: float = 0.5
    max_delay: float = 30.0
    multiplier: float = 2.0
    jitter: float = 0.5
    max_retry_after: float = 300.0

    def __post_init__(self) -> None:
        if self.max_attempts < 1:
            raise ValueError(f"RetryPolicy.max_attempts: must be >= 1, got {self.max_attempts}")
        if not 0.0 <= self.jitter <= 1.0:
            raise ValueError(f"RetryPolicy.jitter: must be in [0, 1], got {self.jitter}")
        if self.base_delay < 0 or self.max_delay < 0:
            raise ValueError("RetryPolicy.base_delay/max_delay: must be >= 0")

    def backoff_bounds(self, retry_number: int) -> tuple[float, float]:
        """The [low, high] range the `retry_number`-th retry (1-based) waits in, without a hint."""
        exponent = max(0, retry_number - 1)
        # min() before the power would overflow for big attempt numbers; log-space avoids it.
        if self.base_delay == 0:
            high = 0.0
        elif exponent * math.log(max(self.multiplier, 1.0)) > math.log(
            max(self.max_delay, 1e-12) / self.base_delay
        ):
            high = self.max_delay
        else:
            high = min(self.max_delay, self.base_delay * self.multiplier**exponent)
        return (1.0 - self.jitter) * high, high

    def delay(
        self, retry_number: int, retry_after: float | None, rng: random.Random
    ) -> float | None:
        """Seconds to wait before the retry, or None when the server's wait is beyond the limit."""
        if retry_after is not None:
            if retry_after > self.max_retry_after:
                return None
            return max(0.0, retry_after) * (1.0 + 0.1 * self.jitter * rng.random())
        low, high = self.backoff_bounds(retry_number)
        return rng.uniform(low, high)


_DURATION_PART = re.compile(r"(\d+(?:\.\d+)?)(ms|h|m|s)")


def parse_duration(value: str | None) -> float | None:
    """Seconds from `x-ratelimit-reset-*` values: "1s", "6m0s", "20ms", "1h2m3.5s" or "12.5"."""
    if value is None:
        return None
    text = value.strip().lower()
    if not text:
        return None
    try:
        return max(0.0, float(text))
    except ValueError:
        pass
    total = 0.0
    pos = 0
    for match in _DURATION_PART.finditer(text):
        if match.start() != pos:
            return None
        number, unit = float(match.group(1)), match.group(2)
        total += number * {"h": 3600.0, "m": 60.0, "s": 1.0, "ms": 0.001}[unit]
        pos = match.end()
    return total if pos == len(text) and pos > 0 else None


def parse_retry_after(
    headers: Mapping[str, str], wall_now: Callable[[], float] = time.time
) -> float | None:
    """The server's requested wait in seconds: `retry-after-ms` first (finer), then `Retry-After`
    as delta-seconds or an HTTP date (relative to `wall_now`, injectable for tests)."""
    lowered = {k.lower(): v for k, v in headers.items()}
    ms = lowered.get("retry-after-ms")
    if ms is not None:
        try:
            return max(0.0, float(ms) / 1000.0)
        except ValueError:
            pass
    value = lowered.get("retry-after")
    if value is None:
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when is None:
        return None
    return max(0.0, when.timestamp() - wall_now())
