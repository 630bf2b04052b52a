"""Counts per role: requests, cache hits, retries, errors, tokens, cost and latency percentiles."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

__all__ = ["Accounting", "RoleStats", "percentile"]


def percentile(values: Sequence[float], q: float) -> float:
    """Nearest-rank percentile (q in [0, 100]); NaN for no values."""
    if not values:
        return math.nan
    ordered = sorted(values)
    rank = max(1, math.ceil(q / 100.0 * len(ordered)))
    return ordered[min(rank, len(ordered)) - 1]


@dataclass
class RoleStats:
    submitted: int = 0
    completed: int = 0  # answered: from the endpoint, the cache or a shared in-flight call
    requests: int = 0  # billed HTTP attempts (re-asks and unknown-outcome attempts included)
    cache_hits: int = 0
    shared: int = 0  # answered by an identical request already in flight (single-flight)
    retries: int = 0
    reasks: int = 0
    errors: int = 0  # requests that failed for good
    prompt_tokens: int = 0
    completion_tokens: int = 0
    prompt_tokens_estimated: int = 0  # responses whose prompt count was our estimate
    usd: float = 0.0
    latencies: list[float] = field(default_factory=list)

    def latency(self, q: float) -> float:
        return percentile(self.latencies, q)


class Accounting:
    def __init__(self, roles: Iterable[str] = ("discriminator", "localizer", "checker")) -> None:
        self.roles: dict[str, RoleStats] = {r: RoleStats() for r in roles}
        self.expected = 0

    def role(self, name: str) -> RoleStats:
        return self.roles.setdefault(name, RoleStats())

    def total(self) -> RoleStats:
        out = RoleStats()
        for stats in self.roles.values():
            for name in (
                "submitted",
                "completed",
                "requests",
                "cache_hits",
                "shared",
                "retries",
                "reasks",
                "errors",
                "prompt_tokens",
                "completion_tokens",
                "prompt_tokens_estimated",
            ):
                setattr(out, name, getattr(out, name) + getattr(stats, name))
            out.usd += stats.usd
            out.latencies.extend(stats.latencies)
        return out

    def as_dict(self) -> dict[str, dict[str, float]]:
        """Plain numbers per role and in total, for JSON reports."""
        out: dict[str, dict[str, float]] = {}
        for name, stats in [*self.roles.items(), ("total", self.total())]:
            out[name] = {
                "submitted": stats.submitted,
                "completed": stats.completed,
                "requests": stats.requests,
                "cache_hits": stats.cache_hits,
                "shared": stats.shared,
                "retries": stats.retries,
                "reasks": stats.reasks,
                "errors": stats.errors,
                "prompt_tokens": stats.prompt_tokens,
                "completion_tokens": stats.completion_tokens,
                "prompt_tokens_estimated": stats.prompt_tokens_estimated,
                "usd": round(stats.usd, 6),
                "latency_p50_s": stats.latency(50),
                "latency_p90_s": stats.latency(90),
                "latency_p99_s": stats.latency(99),
            }
        return out

    def summary_table(self) -> str:
        header = (
            f"{'role':<14}{'done':>7}{'reqs':>7}{'hits':>7}{'retry':>7}{'err':>6}"
            f"{'in tok':>10}{'out tok':>9}{'usd':>10}{'p50 s':>8}{'p90 s':>8}{'p99 s':>8}"
        )
        lines = [header, "-" * len(header)]
        for name, stats in [*self.roles.items(), ("total", self.total())]:
            lines.append(
                f"{name:<14}{stats.completed:>7}{stats.requests:>7}{stats.cache_hits:>7}"
                f"{stats.retries:>7}{stats.errors:>6}{stats.prompt_tokens:>10}"
                f"{stats.completion_tokens:>9}{stats.usd:>10.4f}{_fmt(stats.latency(50)):>8}"
                f"{_fmt(stats.latency(90)):>8}{_fmt(stats.latency(99)):>8}"
            )
        return "\n".join(lines)


def _fmt(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.3f}"
