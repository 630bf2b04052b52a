"""`results.jsonl`: one JSON line per clip and trial, appended and flushed as each finishes.

An interrupted run resumes where it stopped: lines already written are read back, and the pairs
(clip, trial) whose last line says "ok" are skipped. A torn last line (the process killed mid-write)
is ignored on reading and truncated away before appending, so the file stays valid JSON lines.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["REQUIRED_FIELDS", "ResultsFile", "read_results"]

REQUIRED_FIELDS = (
    "clip",
    "trial",
    "status",
    "error",
    "mode",
    "contact",
    "separation",
    "segments",
    "calls",
    "usage",
)


def _parse_lines(path: Path) -> tuple[list[dict[str, Any]], int]:
    """Records of the file and the byte length of its valid prefix."""
    records: list[dict[str, Any]] = []
    valid_bytes = 0
    with path.open("rb") as handle:
        for raw in handle:
            if not raw.endswith(b"\n"):
                break  # torn final line
            try:
                record = json.loads(raw)
            except json.JSONDecodeError:
                break
            records.append(record)
            valid_bytes += len(raw)
    return records, valid_bytes


def read_results(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Every complete record of a results file, in file order."""
    target = Path(path)
    if not target.exists():
        return []
    return _parse_lines(target)[0]


class ResultsFile:
    """Appends records durably; knows which (clip, trial) pairs are finished."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._latest: dict[tuple[str, int], dict[str, Any]] = {}
        if self.path.exists():
            records, valid_bytes = _parse_lines(self.path)
            if valid_bytes != self.path.stat().st_size:
                with self.path.open("r+b") as handle:
                    handle.truncate(valid_bytes)
            for record in records:
                self._latest[(str(record["clip"]), int(record["trial"]))] = record
        self._handle = self.path.open("a", encoding="utf-8")

    def is_done(self, clip: str, trial: int) -> bool:
        record = self._latest.get((clip, trial))
        return record is not None and record.get("status") == "ok"

    def latest(self) -> Iterator[dict[str, Any]]:
        return iter(self._latest.values())

    def append(self, record: dict[str, Any]) -> None:
        missing = [f for f in REQUIRED_FIELDS if f not in record]
        if missing:
            raise ValueError(f"{self.path}: record lacks the fields {missing}")
        line = json.dumps(record, allow_nan=False, separators=(",", ":"))
        self._handle.write(line + "\n")
        self._handle.flush()
        os.fsync(self._handle.fileno())
        self._latest[(str(record["clip"]), int(record["trial"]))] = record

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
