"""The server's request log: one JSON line per request received, and the counts that prove
"no request was answered twice".

A line holds: `t` (Unix time the request arrived), `t_done` (when it was answered), `hash` (sha256 of
the canonical request body; headers such as Authorization are never read into it), `attempt` (how
many times the server has seen this hash, from 1), `role`, `status` (null for a dropped
connection), `fault` (null, "5xx", "429", "drop", "malformed", "slow", "ratelimit" for a genuine
limit refusal, "client_gone" when the client left before the answer, "internal" for a simulator bug), `answered` (a valid answer was delivered), and the tokens billed.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = ["RequestLog", "answered_counts", "max_window_count", "read_log", "repeated_answers"]


class RequestLog:
    """Appends lines and flushes each, so a killed server leaves a whole log up to its last line."""

    def __init__(self, path: Path | str | None) -> None:
        self.path = Path(path) if path is not None else None
        self._file: IO[str] | None = None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("a", encoding="utf-8")

    def write(self, record: dict[str, Any]) -> None:
        if self._file is not None:
            self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_log(path: Path | str) -> list[dict[str, Any]]:
    """Every whole line of a request log (a torn last line, from a kill, is skipped)."""
    records = []
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return records


def _records(source: Path | str | Iterable[dict[str, Any]]) -> Iterable[dict[str, Any]]:
    return read_log(source) if isinstance(source, (str, Path)) else source


def answered_counts(source: Path | str | Iterable[dict[str, Any]]) -> Counter[str]:
    """How many times each content hash got a valid 200 answer."""
    return Counter(r["hash"] for r in _records(source) if r.get("answered"))


def repeated_answers(source: Path | str | Iterable[dict[str, Any]]) -> dict[str, int]:
    """The hashes answered more than once, with their counts (empty when nothing was repeated)."""
    return {h: n for h, n in answered_counts(source).items() if n > 1}


def max_window_count(times: Sequence[float], window_s: float = 60.0) -> int:
    """The most events inside any half-open window [t, t + window_s)."""
    ts = sorted(times)
    best, j = 0, 0
    for i in range(len(ts)):
        while ts[i] - ts[j] >= window_s:
            j += 1
        best = max(best, i - j + 1)
    return best
