"""The orchestrator's configuration: one frozen dataclass, every option with its default.

docs/orchestrator.md explains each option.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .budget import DEFAULT_PRICES, BudgetLimits, PriceTable
from .client import Timeouts
from .clock import Clock
from .errors import ConfigError
from .providers import ProviderProfile, get_profile
from .requests import DEFAULT_PRIORITIES, Role
from .retry import RetryPolicy

__all__ = ["OrchestratorConfig"]


@dataclass(frozen=True)
class OrchestratorConfig:
    """Everything a run needs; see docs/orchestrator.md for each option's meaning."""

    base_url: str
    model: str = "gpt-4o"
    provider: str = "openai"
    api_key_env: str | None = None  # None: the provider's default variable, if it has one
    api_version: str | None = None  # Azure's api-version
    server_version: str | None = None  # vLLM's version (picks guided_json before 0.12)
    concurrency: int = 16
    rpm: float | None = None
    tpm: float | None = None
    rate_margin_s: float = 0.5
    budget: BudgetLimits = field(default_factory=BudgetLimits)
    prices: PriceTable = DEFAULT_PRICES
    timeouts: Timeouts = field(default_factory=Timeouts)
    retry: RetryPolicy = field(default_factory=RetryPolicy)
    cache_path: str | Path | None = None  # None: an in-memory cache for this run only
    cache_synchronous: str = "NORMAL"
    replay: bool = False
    progress: bool | None = None  # None: on when stderr is a TTY
    clock: Clock | None = None
    seed: int | None = None  # of the backoff jitter
    rng: random.Random | None = field(default=None, compare=False)  # wins over seed
    priorities: Mapping[Role, int] = field(default_factory=lambda: DEFAULT_PRIORITIES)
    reask: bool = True
    adapt_to_headers: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.concurrency, int) or self.concurrency < 1:
            raise ConfigError("concurrency", f"must be a positive int, got {self.concurrency!r}")
        for name in ("rpm", "tpm"):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise ConfigError(name, f"must be > 0 or None, got {value!r}")
        if not self.replay and not self.base_url:
            raise ConfigError("base_url", "required unless replay is set")

    def profile(self) -> ProviderProfile:
        return get_profile(
            self.provider, api_version=self.api_version, server_version=self.server_version
        )
