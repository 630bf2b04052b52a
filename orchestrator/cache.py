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

    _COLUMNS = "key, role, model, raw_text, answer, usage, attempts, created"

    @staticmethod
    def _record(row: tuple[Any, ...]) -> CacheRecord:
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

    def get(self, key: str) -> CacheRecord | None:
        return self.get_many([key]).get(key)

    def get_many(self, keys: list[str]) -> dict[str, CacheRecord]:
        found: dict[str, CacheRecord] = {}
        unique = list(dict.fromkeys(keys))
        for start in range(0, len(unique), 500):  # under SQLite's bound-variable limit
            chunk = unique[start : start + 500]
            marks = ",".join("?" * len(chunk))
            query = f"SELECT {self._COLUMNS} FROM answers WHERE key IN ({marks})"
            for row in self._db.execute(query, chunk):
                found[row[0]] = self._record(row)
        return found

    @staticmethod
    def _row(record: CacheRecord) -> tuple[Any, ...]:
        return (
            record.key,
            record.role,
            record.model,
            record.raw_text,
            json.dumps(dict(record.answer), sort_keys=True),
            json.dumps(dict(record.usage), sort_keys=True),
            int(record.attempts),
            float(record.created or time.time()),
        )

    def put(self, record: CacheRecord) -> None:
        self.put_many([record])

    def put_many(self, records: list[CacheRecord]) -> None:
        """All in one transaction: committed together, or (killed midway) not at all."""
        rows = [self._row(r) for r in records]
        self._db.execute("BEGIN IMMEDIATE")
        try:
            self._db.executemany(
                "INSERT OR IGNORE INTO answers VALUES (?, ?, ?, ?, ?, ?, ?, ?)", rows
            )
        except sqlite3.Error:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM answers").fetchone()[0])

    def keys(self) -> list[str]:
        return [r[0] for r in self._db.execute("SELECT key FROM answers ORDER BY key")]

    def integrity(self) -> str:
        return str(self._db.execute("PRAGMA integrity_check").fetchone()[0])

    def close(self) -> None:
        self._db.close()


class SQLiteCache:
    """The async face of SQLiteStore, with two threads and two connections (WAL lets one
    writer and readers work at once), so that answers to commit never queue behind lookups.

    The writer group-commits: puts that arrive while a commit runs are written together in the
    next transaction. A put returns only once its answer is committed.
    """

    def __init__(self, path: str | Path, *, synchronous: str = "NORMAL") -> None:
        self.path = Path(path)
        self._synchronous = synchronous
        self._reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="egoloc-cache-read")
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="egoloc-cache-write")
        self._stores: dict[str, SQLiteStore] = {}
        self._open_lock = threading.Lock()
        self._pending: list[tuple[CacheRecord, asyncio.Future[None]]] = []
        self._pending_lock = threading.Lock()
        self._flush_scheduled = False
        self._lookups: list[tuple[str, asyncio.Future[CacheRecord | None]]] = []
        self._lookup_scheduled = False
        self.commits = 0  # transactions, for the curious: fewer than puts under load

    def _store(self, role: str) -> SQLiteStore:
        with self._open_lock:
            if role not in self._stores:
                # The writer opens first: it creates the file, the schema and WAL mode.
                if role == "read" and "write" not in self._stores:
                    self._stores["write"] = SQLiteStore(self.path, synchronous=self._synchronous)
                self._stores[role] = SQLiteStore(self.path, synchronous=self._synchronous)
            return self._stores[role]

    async def _read(self, fn: Any, *args: Any) -> Any:
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._reader, lambda: fn(self._store("read"), *args))

    async def get(self, key: str) -> CacheRecord | None:
        # Batched like the writes: lookups that arrive while one runs share the next SELECT, so
        # a burst of submissions costs a few thread hops, not one per request.
        loop = asyncio.get_running_loop()
        done: asyncio.Future[CacheRecord | None] = loop.create_future()
        with self._pending_lock:
            self._lookups.append((key, done))
            schedule = not self._lookup_scheduled
            self._lookup_scheduled = True
        if schedule:
            self._reader.submit(self._lookup, loop)
        return await done

    def _lookup(self, loop: asyncio.AbstractEventLoop) -> None:
        with self._pending_lock:
            batch, self._lookups = self._lookups, []
            self._lookup_scheduled = False
        if not batch:
            return
        try:
            found = self._store("read").get_many([key for key, _ in batch])
        except Exception as exc:
            for _, done in batch:
                loop.call_soon_threadsafe(_settle, done, exc)
            return
        for key, done in batch:
            loop.call_soon_threadsafe(_settle, done, None, found.get(key))

    async def put(self, record: CacheRecord) -> None:
        loop = asyncio.get_running_loop()
        done: asyncio.Future[None] = loop.create_future()
        with self._pending_lock:
            self._pending.append((record, done))
            schedule = not self._flush_scheduled
            self._flush_scheduled = True
        if schedule:
            self._writer.submit(self._flush, loop)
        # Shielded: once an answer arrived it is written even if the caller is cancelled now.
        await asyncio.shield(done)

    def _flush(self, loop: asyncio.AbstractEventLoop) -> None:
        with self._pending_lock:
            batch, self._pending = self._pending, []
            self._flush_scheduled = False
        if not batch:
            return
        error: BaseException | None = None
        try:
            self._store("write").put_many([record for record, _ in batch])
            self.commits += 1
        except Exception as exc:  # handed to every waiter of this batch
            error = exc
        for _, done in batch:
            loop.call_soon_threadsafe(_settle, done, error)

    async def count(self) -> int:
        return await self._read(SQLiteStore.count)

    async def keys(self) -> list[str]:
        return await self._read(SQLiteStore.keys)

    async def close(self) -> None:
        loop = asyncio.get_running_loop()
        # The writer first: its queue holds any flush still to run.
        await loop.run_in_executor(self._writer, lambda: None)
        for role, executor in (("write", self._writer), ("read", self._reader)):
            store = self._stores.pop(role, None)
            if store is not None:
                await loop.run_in_executor(executor, store.close)
        self._writer.shutdown(wait=True)
        self._reader.shutdown(wait=True)

    def __repr__(self) -> str:
        return f"SQLiteCache({str(self.path)!r})"


def _settle(done: asyncio.Future[Any], error: BaseException | None, value: Any = None) -> None:
    if done.done():  # its waiter was cancelled
        return
    if error is None:
        done.set_result(value)
    else:
        done.set_exception(error)
