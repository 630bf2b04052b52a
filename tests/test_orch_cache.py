"""The answer cache: durable (WAL), whole after kill -9, and behind the Cache protocol."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap

from egoloc_jax.orchestrator import Cache, CacheRecord, MemoryCache, SQLiteCache, SQLiteStore

WRITER = textwrap.dedent(
    """
    import asyncio, sys
    from egoloc_jax.orchestrator import CacheRecord, SQLiteCache

    async def main(path):
        cache = SQLiteCache(path)
        i = 0
        while True:
            record = CacheRecord(
                key=f"{i:08d}", role="checker", model="m",
                raw_text='{"answer": "yes", "reasoning": "' + "x" * 500 + '"}',
                answer={"answer": "yes", "i": i}, usage={"requests": 1}, attempts=1, created=1.0,
            )
            await cache.put(record)
            print(i, flush=True)  # only after the commit returned
            i += 1

    asyncio.run(main(sys.argv[1]))
    """
)


def test_cache_is_whole_after_kill_minus_9(tmp_path) -> None:
    path = tmp_path / "cache.sqlite"
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        last = -1
        assert proc.stdout is not None
        for line in proc.stdout:
            last = int(line)
            if last >= 300:
                break
        os.kill(proc.pid, signal.SIGKILL)  # mid-stream, without any chance to clean up
    finally:
        proc.kill()
        proc.wait(timeout=30)
        if proc.stdout is not None:
            proc.stdout.close()
    assert last >= 300
    store = SQLiteStore(path)
    assert store.integrity() == "ok"
    keys = store.keys()
    # Every answer acknowledged before the kill is there, and every row is readable.
    assert len(keys) >= last + 1
    assert keys == [f"{i:08d}" for i in range(len(keys))]
    for key in keys[:: max(1, len(keys) // 50)]:
        record = store.get(key)
        assert record is not None and json.loads(record.raw_text)["answer"] == "yes"
        assert record.answer["i"] == int(key)
    store.close()


async def test_sqlite_cache_round_trip_and_wal(tmp_path) -> None:
    path = tmp_path / "sub" / "cache.sqlite"
    cache = SQLiteCache(path)
    assert isinstance(cache, Cache) and isinstance(MemoryCache(), Cache)
    record = CacheRecord(
        "k1", "localizer", "gpt-4o", '{"frame": 3}', {"frame": 3}, {"usd": 0.1}, 2, 5.0
    )
    await cache.put(record)
    await cache.put(CacheRecord("k1", "localizer", "gpt-4o", '{"frame": 4}', {"frame": 4}))
    assert await cache.get("k1") == record  # first answer wins: content-addressed
    assert await cache.get("nope") is None
    assert await cache.count() == 1
    await cache.close()
    mode = sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"
    reopened = SQLiteCache(path)
    assert (await reopened.get("k1")) == record
    await reopened.close()


async def test_concurrent_puts_group_commit_and_batched_gets(tmp_path) -> None:
    import asyncio

    cache = SQLiteCache(tmp_path / "c.sqlite")
    records = [
        CacheRecord(f"k{i:04d}", "checker", "m", f'{{"answer": "yes", "i": {i}}}', {"i": i})
        for i in range(600)
    ]
    await asyncio.gather(*(cache.put(r) for r in records))
    assert await cache.count() == 600
    assert 1 <= cache.commits < 600  # puts that queued up shared transactions
    keys = [f"k{i:04d}" for i in range(0, 1200, 2)]  # half of them are misses
    got = await asyncio.gather(*(cache.get(k) for k in keys))
    for key, record in zip(keys, got, strict=True):
        i = int(key[1:])
        assert (record is not None) == (i < 600)
        if record is not None:
            assert record.answer == {"i": i}
    await cache.close()
    store = SQLiteStore(tmp_path / "c.sqlite")
    assert store.count() == 600 and store.integrity() == "ok"
    store.close()
