"""What a submission returns: the validated answer and how it was obtained."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .requests import Role

__all__ = ["VLMResult", "zero_usage"]


def zero_usage(seconds: float) -> dict[str, Any]:
    return {
        "requests": 0,
        "prompt_tokens": 0,
        "completion_tokens": 0,
        "tokens": 0,
        "usd": 0.0,
        "seconds": seconds,
        "prompt_tokens_estimated": False,
    }


@dataclass(frozen=True)
class VLMResult:
    """A validated answer and how it was obtained.

    `usage` is what THIS submission cost: zero requests and dollars when it came from the cache
    (`cached`) or from an identical request in flight (`shared`).
    """

    role: Role
    answer: Any
    raw_text: str
    usage: Mapping[str, Any]
    cache_key: str
    cached: bool
    attempts: int
    latency_s: float
    clip_id: str = ""
    shared: bool = False
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def answer_dict(self) -> dict[str, Any]:
        if dataclasses.is_dataclass(self.answer) and not isinstance(self.answer, type):
            return dataclasses.asdict(self.answer)
        return dict(self.answer) if isinstance(self.answer, Mapping) else {"value": self.answer}

    def call_record(self) -> dict[str, Any]:
        """The entry for a results line's `calls` list (DESIGN.md section 3)."""
        return {
            "role": self.role.value,
            **dict(self.metadata),
            "answer": self.answer_dict(),
            "cache_key": self.cache_key,
            "cached": self.cached,
            "usage": dict(self.usage),
        }
