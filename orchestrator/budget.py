"""A budget in requests, tokens and US dollars, with the price table that converts tokens to $.

Admission reserves a request's estimate; billed attempts are charged as they happen; the
reservation is released when the request ends. A new submission that would take spent +
reserved past a limit raises BudgetExhausted, so a run stops cleanly while the work already in
flight (and its retries) finishes. An attempt whose outcome is unknown (a timeout, a dropped
connection) is charged too: the provider may have processed it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from .errors import BudgetExhausted

__all__ = [
    "DEFAULT_PRICES",
    "PRICES_AS_OF",
    "Budget",
    "BudgetLimits",
    "Price",
    "PriceTable",
    "Reservation",
]


@dataclass(frozen=True)
class Price:
    """US dollars per one million tokens."""

    input_per_m: float
    output_per_m: float

    def cost(self, prompt_tokens: float, completion_tokens: float) -> float:
        return (prompt_tokens * self.input_per_m + completion_tokens * self.output_per_m) / 1e6


# Standard (non-batch, uncached-input) list prices per 1M tokens as published by OpenAI and
# Google; check them before trusting a dollar figure. The simulated VLM bills as gpt-4o.
PRICES_AS_OF = "2025-06-01"
_DEFAULT = {
    "gpt-4o": Price(2.50, 10.00),
    "gpt-4o-2024-08-06": Price(2.50, 10.00),
    "gpt-4o-mini": Price(0.15, 0.60),
    "gpt-4.1": Price(2.00, 8.00),
    "gpt-4.1-mini": Price(0.40, 1.60),
    "gemini-2.0-flash": Price(0.10, 0.40),
}


@dataclass(frozen=True)
class PriceTable:
    prices: Mapping[str, Price] = field(default_factory=lambda: MappingProxyType(dict(_DEFAULT)))
    as_of: str = PRICES_AS_OF

    def price(self, model: str) -> Price | None:
        if model in self.prices:
            return self.prices[model]
        # Dated snapshots ("gpt-4o-2024-11-20") bill like their family unless listed.
        best = max((m for m in self.prices if model.startswith(m + "-")), key=len, default=None)
        return self.prices[best] if best else None

    def cost(self, model: str, prompt_tokens: float, completion_tokens: float) -> float:
        price = self.price(model)
        return 0.0 if price is None else price.cost(prompt_tokens, completion_tokens)


DEFAULT_PRICES = PriceTable()


@dataclass(frozen=True)
class BudgetLimits:
    """None means unlimited."""

    requests: int | None = None
    tokens: int | None = None
    usd: float | None = None


@dataclass
class Reservation:
    """What admission set aside for one request; billed attempts draw it down first."""

    remaining: dict[str, float]
    released: bool = False


class Budget:
    def __init__(self, limits: BudgetLimits | None = None) -> None:
        self.limits = limits or BudgetLimits()
        self.spent = {"requests": 0.0, "tokens": 0.0, "usd": 0.0}
        self.reserved = {"requests": 0.0, "tokens": 0.0, "usd": 0.0}

    def _limit(self, dimension: str) -> float:
        value = getattr(self.limits, dimension)
        return math.inf if value is None else float(value)

    def exhausted(self) -> str | None:
        """The first dimension already spent to its limit, or None."""
        for dim in ("requests", "tokens", "usd"):
            if self.spent[dim] >= self._limit(dim):
                return dim
        return None

    def reserve(self, requests: float, tokens: float, usd: float) -> Reservation:
        """Admit new work or raise BudgetExhausted; nothing is reserved when it raises."""
        want = {"requests": requests, "tokens": tokens, "usd": usd}
        for dim, amount in want.items():
            limit = self._limit(dim)
            committed = self.spent[dim] + self.reserved[dim]
            if committed + amount > limit + 1e-12:
                raise BudgetExhausted(dim, limit, committed)
        for dim, amount in want.items():
            self.reserved[dim] += amount
        return Reservation(remaining=dict(want))

    def charge(
        self,
        requests: float,
        tokens: float,
        usd: float,
        reservation: Reservation | None = None,
    ) -> None:
        """A billed attempt, charged even past the limit (it already happened). It draws down
        `reservation` first so that spent + reserved never counts the same request twice."""
        for dim, amount in (("requests", requests), ("tokens", tokens), ("usd", usd)):
            self.spent[dim] += amount
            if reservation is not None and not reservation.released:
                take = min(reservation.remaining[dim], amount)
                reservation.remaining[dim] -= take
                self.reserved[dim] -= take

    def release(self, reservation: Reservation) -> None:
        """Return what is left of a reservation (idempotent)."""
        if reservation.released:
            return
        reservation.released = True
        for dim, amount in reservation.remaining.items():
            self.reserved[dim] -= amount
            reservation.remaining[dim] = 0.0

    def snapshot(self) -> dict[str, dict[str, float | None]]:
        return {
            "spent": dict(self.spent),
            "reserved": dict(self.reserved),
            "limits": {
                "requests": self.limits.requests,
                "tokens": self.limits.tokens,
                "usd": self.limits.usd,
            },
        }
