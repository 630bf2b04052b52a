"""Content-addressed answer cache behind a small interface.

`Cache` is the Protocol the orchestrator uses; `SQLiteCache` is the local, durable one (a Redis
one can replace it without touching callers). SQLite runs in WAL mode with synchronous=NORMAL
by default: every answer is its own committed transaction as soon as it arrives, and a WAL
commit survives the process being killed (kill -9) at any instant; FULL adds an fsync per commit
for power loss. One dedicated thread owns the connection, so there is exactly one writer and the
event loop never blocks on disk.
"""

from __future__ import annotations

import asyncio
import json
import sqlite3
import threading
import time
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

__all__ = ["CACHE_FORMAT", "Cache", "CacheRecord", "MemoryCache", "SQLiteCache", "SQLiteStore"]

CACHE_FORMAT = "egoloc-vlm-cache/1"


@dataclass(frozen=True)
class CacheRecord:
    """One validated answer, as first obtained (its usage is what that first run paid)."""

    key: str
    role: str
    model: str
    raw_text: str
    answer: Mapping[str, Any]
    usage: Mapping[str, Any] = field(default_factory=dict)
    attempts: int = 1
    created: float = 0.0


@runtime_checkable
class Cache(Protocol):
    async def get(self, key: str) -> CacheRecord | None: ...

    async def put(self, record: CacheRecord) -> None: ...

    async def close(self) -> None: ...


class MemoryCache:
    """A process-local cache (no durability); for runs without a cache path, and for tests."""

    def __init__(self) -> None:
        self._rows: dict[str, CacheRecord] = {}

    async def get(self, key: str) -> CacheRecord | None:
        return self._rows.get(key)

    async def put(self, record: CacheRecord) -> None:
        self._rows.setdefault(record.key, record)  # first answer wins, like SQLite's OR IGNORE

    async def close(self) -> None:
        return None

    def __len__(self) -> int:
        return len(self._rows)


_SCHEMA = """
CREATE TABLE IF NOT EXISTS answers (
    key TEXT PRIMARY KEY,
    role TEXT NOT NULL,
    model TEXT NOT NULL,
    raw_text TEXT NOT NULL,
    answer TEXT NOT NULL,
    usage TEXT NOT NULL,
    attempts INTEGER NOT NULL,
    created REAL NOT NULL
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


class SQLiteStore:
    """The synchronous store: use from one thread (SQLiteCache gives it its own)."""

    def __init__(self, path: str | Path, *, synchronous: str = "NORMAL") -> None:
        if synchronous.upper() not in ("NORMAL", "FULL"):
            raise ValueError(f"SQLiteStore.synchronous: NORMAL or FULL, got {synchronous!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # isolation_level=None: autocommit, so each put is one committed transaction.
        self._db = sqlite3.connect(
            str(self.path), isolation_level=None, check_same_thread=False, timeout=30.0
        )
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(f"PRAGMA synchronous={synchronous.upper()}")
        self._db.executescript(_SCHEMA)
        row = self._db.execute("SELECT value FROM meta WHERE name='format'").fetchone()
        if row is None:
            self._db.execute("INSERT OR IGNORE INTO meta VALUES ('format', ?)", (CACHE_FORMAT,))
        elif row[0] != CACHE_FORMAT:
            raise ValueError(f"{self.path}: meta.format is {row[0]!r}, expected {CACHE_FORMAT!r}")

    def get(self, key: str) -> CacheRecord | None:
        row = self._db.execute(
            "SELECT key, role, model, raw_text, answer, usage, attempts, created "
            "FROM answers WHERE key = ?",
            (key,),
        ).fetchone()
        if row is None:
            return None
        return CacheRecord(
            key=row[0],
            role=row[1],
            model=row[2],
            raw_text=row[3],
            answer=json.loads(row[4]),
            usage=json.loads(row[5]),
            attempts=int(row[6]),
            created=float(row[7]),
        )

    def put(self, record: CacheRecord) -> None:
        self._db.execute(
            "INSERT OR IGNORE INTO answers VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                record.key,
                record.role,
                record.model,
                record.raw_text,
                json.dumps(dict(record.answer), sort_keys=True),
                json.dumps(dict(record.usage), sort_keys=True),
                int(record.attempts),
                float(record.created or time.time()),
            ),
        )

    def count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM answers").fetchone()[0])

    def keys(self) -> list[str]:
        return [r[0] for r in self._db.execute("SELECT key FROM answers ORDER BY key")]

    def integrity(self) -> str:
        return str(self._db.execute("PRAGMA integrity_check").fetchone()[0])

    def close(self) -> None:
        self._db.close()


class SQLiteCache:
    """The async face of SQLiteStore: every call runs on one dedicated thread, in order."""

    def __init__(self, path: str | Path, *, synchronous: str = "NORMAL") -> None:
        self.path = Path(path)
        self._synchronous = synchronous
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="egoloc-cache")
        self._store: SQLiteStore | None = None
        self._open_lock = threading.Lock()

    def _ensure(self) -> SQLiteStore:
        with self._open_lock:
            if self._store is None:
                self._store = SQLiteStore(self.path, synchronous=self._synchronous)
            return self._store

    async def _run(self, fn: Any, *args: Any) -> Any:
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._executor, lambda: fn(self._ensure(), *args))

    async def get(self, key: str) -> CacheRecord | None:
        return await self._run(SQLiteStore.get, key)

    async def put(self, record: CacheRecord) -> None:
        # Shielded: once an answer arrived it is written even if the caller is cancelled now.
        await asyncio.shield(self._run(SQLiteStore.put, record))

    async def count(self) -> int:
        return await self._run(SQLiteStore.count)

    async def keys(self) -> list[str]:
        return await self._run(SQLiteStore.keys)

    async def close(self) -> None:
        if self._store is not None:
            await self._run(SQLiteStore.close)
            self._store = None
        self._executor.shutdown(wait=True)

    def __repr__(self) -> str:
        return f"SQLiteCache({str(self.path)!r})"
