"""Limits as separate objects: a priority-ordered concurrency cap, and a rate limiter.

The rate limiter keeps requests-per-minute and tokens-per-minute buckets as sliding windows: a
debit stays in its bucket for exactly one window (60 s), so no window of that length ever holds
more than the limit. (A classic refilling bucket of capacity L lets 2L through in the first
minute after an idle spell, which is what providers' own sliding counters punish.) Debits are
made by the estimate and reconciled to the usage the endpoint reports. The buckets adapt to
`x-ratelimit-limit/remaining/reset-requests/-tokens` headers, and a 429's Retry-After pauses
every sender, not only the one that got it.

Both objects create their futures in the running loop, release everything on cancellation, and
read time only through the injected Clock.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import math
from collections import deque
from collections.abc import AsyncIterator, Callable, Mapping
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from .clock import Clock, MonotonicClock
from .retry import parse_duration

__all__ = [
    "ConcurrencyLimiter",
    "LocalRateLimiter",
    "RateLimiter",
    "RatePermit",
    "SlidingWindowBucket",
]


class _PriorityTurns:
    """Futures handed out highest priority first, FIFO within a priority."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, asyncio.Future[None]]] = []
        self._seq = itertools.count()

    def push(self, priority: int) -> asyncio.Future[None]:
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._heap, (-priority, next(self._seq), future))
        return future

    def _drop_dead(self) -> None:
        while self._heap and self._heap[0][2].done():
            heapq.heappop(self._heap)

    def __len__(self) -> int:
        return sum(1 for _, _, f in self._heap if not f.done())

    def any_waiting(self) -> bool:
        self._drop_dead()
        return bool(self._heap)

    def hand_over(self) -> bool:
        """Wake the best waiter; False when nobody is waiting."""
        self._drop_dead()
        if not self._heap:
            return False
        _, _, future = heapq.heappop(self._heap)
        future.set_result(None)
        return True


async def _wait_turn(turns: _PriorityTurns, priority: int, give_back: Callable[[], None]) -> None:
    """Wait for a hand-over; if cancelled just as one arrived, pass it on so nothing leaks."""
    future = turns.push(priority)
    received = False
    try:
        await future
        received = True
    finally:
        if not received:
            if future.done() and not future.cancelled():
                give_back()
            else:
                future.cancel()


class ConcurrencyLimiter:
    """A semaphore whose waiters are served by priority (higher first), FIFO within one."""

    def __init__(self, limit: int) -> None:
        if not isinstance(limit, int) or limit < 1:
            raise ValueError(f"ConcurrencyLimiter.limit: must be a positive int, got {limit!r}")
        self.limit = limit
        self._free = limit
        self._turns = _PriorityTurns()

    @property
    def in_use(self) -> int:
        return self.limit - self._free

    @property
    def waiting(self) -> int:
        return len(self._turns)

    async def acquire(self, priority: int = 0) -> None:
        if self._free > 0 and not self._turns.any_waiting():
            self._free -= 1
            return
        # The permit is handed over directly by release(), so _free is not touched here.
        await _wait_turn(self._turns, priority, self.release)

    def release(self) -> None:
        if not self._turns.hand_over():
            if self._free >= self.limit:
                raise RuntimeError("ConcurrencyLimiter.release: released more than acquired")
            self._free += 1

    @asynccontextmanager
    async def slot(self, priority: int = 0) -> AsyncIterator[None]:
        await self.acquire(priority)
        try:
            yield
        finally:
            self.release()

    def __repr__(self) -> str:
        return (
            f"ConcurrencyLimiter(limit={self.limit}, in_use={self.in_use}, waiting={self.waiting})"
        )


class _Entry:
    __slots__ = ("alive", "amount", "t")

    def __init__(self, t: float, amount: float) -> None:
        self.t = t
        self.amount = amount
        self.alive = True


class SlidingWindowBucket:
    """At most `limit` units in any `window` seconds; debits can be corrected afterwards."""

    def __init__(self, limit: float | None, window: float = 60.0) -> None:
        if limit is not None and limit <= 0:
            raise ValueError(f"SlidingWindowBucket.limit: must be > 0 or None, got {limit!r}")
        self.limit = limit
        self.window = window
        self._entries: deque[_Entry] = deque()
        self.used = 0.0

    def _expire(self, now: float) -> None:
        edge = now - self.window
        while self._entries and self._entries[0].t <= edge:
            entry = self._entries.popleft()
            entry.alive = False
            self.used -= entry.amount
        if not self._entries:
            self.used = 0.0  # keep float drift from accumulating

    def in_window(self, now: float) -> float:
        self._expire(now)
        return self.used

    def wait_time(self, amount: float, now: float) -> float:
        """Seconds until `amount` fits; 0 when it fits now."""
        if self.limit is None:
            return 0.0
        if amount > self.limit:
            raise ValueError(
                f"a single request of {amount:g} exceeds the per-window limit {self.limit:g}"
            )
        self._expire(now)
        excess = self.used + amount - self.limit
        if excess <= 1e-9:
            return 0.0
        freed = 0.0
        for entry in self._entries:
            freed += entry.amount
            if freed >= excess - 1e-9:
                return max(0.0, entry.t + self.window - now) + 1e-6
        return self.window

    def debit(self, amount: float, now: float) -> _Entry:
        self._expire(now)
        entry = _Entry(now, float(amount))
        self._entries.append(entry)
        self.used += entry.amount
        return entry

    def adjust(self, entry: _Entry, amount: float) -> None:
        """Reconcile a debit to what was really used (no effect once it left the window)."""
        if entry.alive:
            self.used += float(amount) - entry.amount
            entry.amount = float(amount)


@dataclass
class _ServerCap:
    """The endpoint's own count, from its last headers: `level` left at time `at`, refilling at
    `rate` per second up to `capacity`, and irrelevant after `until` (its full reset)."""

    level: float
    at: float
    rate: float
    capacity: float
    until: float

    def available(self, now: float) -> float:
        return min(self.capacity, self.level + max(0.0, now - self.at) * self.rate)

    def wait(self, need: float, now: float) -> float:
        deficit = need - self.available(now)
        if deficit <= 0:
            return 0.0
        by_refill = deficit / self.rate if self.rate > 0 else math.inf
        return min(by_refill, self.until - now)

    def debit(self, need: float, now: float) -> None:
        self.level = self.available(now) - need
        self.at = now


@dataclass
class RatePermit:
    """One debit: the estimate taken, reconciled later with `LocalRateLimiter.reconcile`."""

    tokens: int
    at: float
    request_entry: _Entry | None = field(default=None, repr=False)
    token_entry: _Entry | None = field(default=None, repr=False)


@runtime_checkable
class RateLimiter(Protocol):
    """The interface a shared (Ray actor, Redis) limiter implements to replace the local one."""

    async def acquire(self, tokens: int, priority: int = 0) -> RatePermit: ...

    def reconcile(self, permit: RatePermit, actual_tokens: int) -> None: ...

    def observe_headers(self, headers: Mapping[str, str]) -> None: ...

    def pause_until(self, when: float) -> None: ...


class LocalRateLimiter:
    """Requests-per-minute and tokens-per-minute buckets for one process."""

    def __init__(
        self,
        rpm: float | None = None,
        tpm: float | None = None,
        *,
        clock: Clock | None = None,
        window: float = 60.0,
        margin: float = 0.0,
        adapt_to_headers: bool = True,
    ) -> None:
        self.clock: Clock = clock or MonotonicClock()
        # `margin` keeps each debit a little longer than the window: a request is counted by the
        # endpoint when it arrives, a network delay after we debit it, and that delay varies.
        self.requests = SlidingWindowBucket(rpm, window + margin)
        self.tokens = SlidingWindowBucket(tpm, window + margin)
        self.configured = (rpm, tpm)
        self.adapt = adapt_to_headers
        self._server: dict[str, _ServerCap] = {}
        self._paused_until = -math.inf
        self._turns = _PriorityTurns()
        self._busy = False  # someone holds the turn (is timing its debit)
        self.waits = 0  # how often a caller had to sleep, for the summary

    def _wait_time(self, tokens: int, now: float) -> float:
        wait = max(
            self._paused_until - now,
            self.requests.wait_time(1, now),
            self.tokens.wait_time(tokens, now),
        )
        for name, need in (("requests", 1), ("tokens", tokens)):
            cap = self._server.get(name)
            if cap is None:
                continue
            if now >= cap.until:
                del self._server[name]
            else:
                wait = max(wait, cap.wait(need, now))
        return max(0.0, wait)

    def _pass_turn(self) -> None:
        if not self._turns.hand_over():
            self._busy = False

    async def acquire(self, tokens: int, priority: int = 0) -> RatePermit:
        if self._busy or self._turns.any_waiting():
            await _wait_turn(self._turns, priority, self._pass_turn)
        else:
            self._busy = True
        try:
            while True:
                now = self.clock.now()
                wait = self._wait_time(tokens, now)
                if wait <= 0:
                    return self._debit(tokens, now)
                self.waits += 1
                await self.clock.sleep(wait)
        finally:
            self._pass_turn()

    def _debit(self, tokens: int, now: float) -> RatePermit:
        for name, need in (("requests", 1), ("tokens", tokens)):
            cap = self._server.get(name)
            if cap is not None:
                cap.debit(need, now)
        return RatePermit(
            tokens=tokens,
            at=now,
            request_entry=self.requests.debit(1, now),
            token_entry=self.tokens.debit(tokens, now),
        )

    def reconcile(self, permit: RatePermit, actual_tokens: int) -> None:
        if permit.token_entry is not None:
            self.tokens.adjust(permit.token_entry, actual_tokens)
        permit.tokens = actual_tokens

    def pause_until(self, when: float) -> None:
        self._paused_until = max(self._paused_until, when)

    @property
    def paused_until(self) -> float:
        """The clock time until which every sender waits (-inf when never paused)."""
        return self._paused_until

    def observe_headers(self, headers: Mapping[str, str]) -> None:
        if not self.adapt:
            return
        lowered = {k.lower(): v for k, v in headers.items()}
        now = self.clock.now()
        for name, bucket, configured in (
            ("requests", self.requests, self.configured[0]),
            ("tokens", self.tokens, self.configured[1]),
        ):
            limit = _number(lowered.get(f"x-ratelimit-limit-{name}"))
            if limit is not None and limit > 0:
                # The endpoint may be stricter than the configuration, never looser.
                bucket.limit = limit if configured is None else min(configured, limit)
            remaining = _number(lowered.get(f"x-ratelimit-remaining-{name}"))
            reset = parse_duration(lowered.get(f"x-ratelimit-reset-{name}"))
            if remaining is None or reset is None or reset <= 0:
                continue
            # `reset` is the time until the endpoint's count is whole again, so it refills
            # (limit - remaining) in `reset` seconds. Waiting for the whole reset whenever
            # remaining hits 0 would halve the throughput of a client running at the limit.
            if limit is not None and limit > remaining:
                rate, capacity = (limit - remaining) / reset, limit
            else:
                rate, capacity = 0.0, max(remaining, 0.0)
            self._server[name] = _ServerCap(
                level=remaining, at=now, rate=rate, capacity=capacity, until=now + reset
            )

    def __repr__(self) -> str:
        return (
            f"LocalRateLimiter(rpm={self.requests.limit}, tpm={self.tokens.limit}, "
            f"waiting={len(self._turns)})"
        )


def _number(value: str | None) -> float | None:
    if value is None:
        return None
    try:
        return float(value)
    except ValueError:
        return None
