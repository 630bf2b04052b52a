"""Clocks: the limiter, the backoff and the latency figures read time only through a Clock.

`MonotonicClock` is the real one. `FakeClock` is virtual time for tests: sleepers wait on a heap
of deadlines, and once every runnable task has had its turn the clock jumps to the next deadline,
so a test of minutes of rate limiting runs in milliseconds and never sleeps for real.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "FakeClock", "MonotonicClock"]


@runtime_checkable
class Clock(Protocol):
    """Seconds on a monotonic scale, and a way to wait on that scale."""

    def now(self) -> float: ...

    async def sleep(self, seconds: float) -> None: ...


class MonotonicClock:
    """The real clock: `time.monotonic` and `asyncio.sleep`."""

    def now(self) -> float:
        return time.monotonic()

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(0.0, seconds))

    def __repr__(self) -> str:
        return "MonotonicClock()"


class FakeClock:
    """Virtual time that advances only when every task is waiting on it.

    `settle_rounds` is how many event-loop turns the driver yields before it decides that the
    runnable tasks have all reached a sleep; a chain of awaits resolving one another needs one turn
    per link, so it is generous. Real I/O (a test server) may still be in flight when the clock
    jumps; that only makes virtual time run faster, never makes a sleeper wake early in virtual time.
    """

    def __init__(self, start: float = 0.0, *, settle_rounds: int = 64) -> None:
        self._now = float(start)
        self._settle_rounds = settle_rounds
        self._waiters: list[tuple[float, int, asyncio.Future[None]]] = []
        self._seq = itertools.count()
        self._driver: asyncio.Task[None] | None = None
        self.sleeps: list[float] = []  # every requested duration, for tests of the backoff

    def now(self) -> float:
        return self._now

    async def sleep(self, seconds: float) -> None:
        self.sleeps.append(float(seconds))
        if seconds <= 0:
            await asyncio.sleep(0)
            return
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._waiters, (self._now + float(seconds), next(self._seq), future))
        if self._driver is None or self._driver.done():
            self._driver = asyncio.get_running_loop().create_task(self._drive())
        await future

    def advance(self, seconds: float) -> None:
        """Move time forward by hand and wake every sleeper whose deadline has come."""
        self._now += float(seconds)
        self._wake_due()

    @property
    def pending(self) -> int:
        """Sleepers still waiting (cancelled ones excluded)."""
        return sum(1 for _, _, f in self._waiters if not f.done())

    def _wake_due(self) -> None:
        while self._waiters and self._waiters[0][0] <= self._now:
            _, _, future = heapq.heappop(self._waiters)
            if not future.done():
                future.set_result(None)

    async def _drive(self) -> None:
        while True:
            for _ in range(self._settle_rounds):
                await asyncio.sleep(0)
            while self._waiters and self._waiters[0][2].done():
                heapq.heappop(self._waiters)  # a cancelled sleeper
            if not self._waiters:
                return
            self._now = max(self._now, self._waiters[0][0])
            self._wake_due()

    def __repr__(self) -> str:
        return f"FakeClock(now={self._now:.6f}, pending={self.pending})"
