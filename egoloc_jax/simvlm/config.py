"""Settings of the simulated VLM: what it gets wrong, how slow it is, and how it misbehaves.

Every probability is per request. Figures obtained with this server describe the pipeline around it,
never GPT-4o (docs/simvlm.md).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass, fields
from pathlib import Path

__all__ = ["LOOPBACK_HOSTS", "SimVLMConfig", "SimVLMConfigError"]

LOOPBACK_HOSTS = ("127.0.0.1", "::1", "localhost")


class SimVLMConfigError(ValueError):
    """A setting of the simulated VLM is out of range. It names the field."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"SimVLMConfig.{field}: {message}")


@dataclass(frozen=True)
class SimVLMConfig:
    """All knobs of the simulated VLM.

    Error rates are the hallucination stand-ins of each role; the localizer's rate is quoted for a
    2 x 2 grid and grows with the tile count (errors.py). `error_scale` multiplies every rate, so 0
    injects no error: its only mistakes are those of its 2D perception (a perfect judge, for
    checking the method's logic, is egoloc_jax.evaluation.perfect_judge).
    """

    host: str = "127.0.0.1"
    port: int = 0
    allow_non_loopback: bool = False
    model: str = "gpt-4o-sim"
    seed: int = 0

    # Error model (errors.py).
    error_scale: float = 1.0
    discriminator_error: float = 0.10
    localizer_error: float = 0.15
    checker_error: float = 0.10
    localizer_error_cap: float = 0.75

    # Latency: lognormal with this median (0 = answer at once) and log-space spread.
    latency_ms: float = 0.0
    latency_sigma: float = 0.5

    # Rate limits over sliding 60 s windows (0 = unlimited).
    rpm: int = 0
    tpm: int = 0

    # Faults, each a probability per request attempt; together at most 1.
    fault_5xx: float = 0.0
    fault_429: float = 0.0
    fault_drop: float = 0.0
    fault_malformed: float = 0.0
    fault_slow: float = 0.0
    slow_s: float = 90.0

    log_path: Path | None = None
    # Threads that decode and judge pictures (OpenCV and NumPy release the GIL).
    workers: int = 2

    def __post_init__(self) -> None:
        probabilities = (
            "discriminator_error",
            "localizer_error",
            "checker_error",
            "localizer_error_cap",
            "fault_5xx",
            "fault_429",
            "fault_drop",
            "fault_malformed",
            "fault_slow",
        )
        for name in probabilities:
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise SimVLMConfigError(name, f"must be a probability in [0, 1], got {value}")
        total = sum(getattr(self, f.name) for f in fields(self) if f.name.startswith("fault_"))
        if total > 1.0 + 1e-9:
            raise SimVLMConfigError("fault_*", f"fault probabilities sum to {total:.3f} > 1")
        for name in ("error_scale", "latency_ms", "latency_sigma", "slow_s"):
            if getattr(self, name) < 0:
                raise SimVLMConfigError(name, f"must be >= 0, got {getattr(self, name)}")
        for name in ("rpm", "tpm"):
            if getattr(self, name) < 0:
                raise SimVLMConfigError(
                    name, f"must be >= 0 (0 = unlimited), got {getattr(self, name)}"
                )
        if self.workers < 1:
            raise SimVLMConfigError("workers", f"must be >= 1, got {self.workers}")
        if not 0 <= self.port <= 65535:
            raise SimVLMConfigError("port", f"must be in [0, 65535], got {self.port}")
        if not self.allow_non_loopback and not is_loopback(self.host):
            raise SimVLMConfigError(
                "host",
                f"{self.host!r} is not a loopback address; the simulated VLM binds only "
                "127.0.0.1 unless allow_non_loopback is set",
            )


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
