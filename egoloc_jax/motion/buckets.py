"""Length buckets: clips of different lengths share a few padded shapes, so jit compiles once per
bucket, never once per clip."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["DEFAULT_BUCKETS", "Batch", "bucket_for", "plan_batches"]

# Powers of two from 16 frames (3 s at 5 fps) to 4096 (over 2 min at 30 fps); longer clips get
# the next power of two.
DEFAULT_BUCKETS: tuple[int, ...] = (16, 32, 64, 128, 256, 512, 1024, 2048, 4096)

Item = TypeVar("Item")


def bucket_for(length: int, buckets: Sequence[int] = DEFAULT_BUCKETS) -> int:
    """The smallest bucket that holds `length` frames."""
    if length <= 0:
        raise ValueError(f"a clip needs at least one frame, got {length}")
    for size in buckets:
        if length <= size:
            return size
    size = buckets[-1]
    while size < length:
        size *= 2
    return size


@dataclass(frozen=True)
class Batch(Generic[Item]):
    """Items of one bucket, processed together; `bucket` is the padded length."""

    bucket: int
    items: tuple[Item, ...]


def plan_batches(
    items: Iterable[tuple[Item, int]],
    *,
    frame_budget: int = 1024,
    buckets: Sequence[int] = DEFAULT_BUCKETS,
) -> Iterator[Batch[Item]]:
    """Group (item, length) pairs into batches of one bucket, streaming.

    A batch holds at most frame_budget // bucket items (at least one), so the padded depth of a
    batch stays within a fixed number of frames in memory whatever the clip lengths. Items are
    emitted as soon as their bucket's batch is full; the rest at the end, smallest bucket first.
    """
    pending: dict[int, list[Item]] = {}
    for item, length in items:
        bucket = bucket_for(length, buckets)
        group = pending.setdefault(bucket, [])
        group.append(item)
        if len(group) >= max(1, frame_budget // bucket):
            yield Batch(bucket, tuple(group))
            pending[bucket] = []
    for bucket in sorted(pending):
        if pending[bucket]:
            yield Batch(bucket, tuple(pending[bucket]))
