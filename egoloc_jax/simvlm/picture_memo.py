"""A bounded memo of the simulated VLM's per-picture judgements, keyed by the picture's pixels.

`judge_contact` is a pure function of the pixels and the perception parameters, and a corpus run
shows the server the same picture many times: a trial redraws most of the previous trial's anchors,
so the same crop pair or grid tile comes back with a different request key (and so a fresh error
draw). On the DeskTIL-like paper corpus two pictures in three are repeats within one method's run,
and the judgement is most of the server's CPU. Answers are unchanged: only the perception is reused,
never an error draw.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import numpy as np

from egoloc_jax.simvlm.perception import ContactState, PerceptionParams, judge_contact

__all__ = ["PictureMemo", "judge_contact_memoized"]

DEFAULT_MAX_ENTRIES = 65_536  # a ContactState is a few hundred bytes: tens of MB at most


class PictureMemo:
    """Least-recently-used judgements, safe to share between the server's worker threads."""

    def __init__(self, max_entries: int = DEFAULT_MAX_ENTRIES) -> None:
        if max_entries < 1:
            raise ValueError(f"PictureMemo: max_entries must be >= 1, got {max_entries}")
        self.max_entries = max_entries
        self._entries: OrderedDict[tuple, ContactState] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(image: np.ndarray, params: PerceptionParams) -> tuple:
        pixels = np.ascontiguousarray(image)
        digest = hashlib.blake2b(memoryview(pixels).cast("B"), digest_size=16).digest()
        return (params, pixels.shape, pixels.dtype.str, digest)

    def judge(self, image: np.ndarray, params: PerceptionParams | None = None) -> ContactState:
        p = params or PerceptionParams()
        key = self.key(image, p)
        with self._lock:
            state = self._entries.get(key)
            if state is not None:
                self._entries.move_to_end(key)
                self.hits += 1
                return state
        # Judged outside the lock: two threads may judge the same new picture once each, which
        # costs time but never changes a result.
        state = judge_contact(image, p)
        with self._lock:
            self.misses += 1
            self._entries[key] = state
            self._entries.move_to_end(key)
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)
        return state

    def __len__(self) -> int:
        return len(self._entries)


_SHARED = PictureMemo()


def judge_contact_memoized(
    image: np.ndarray, params: PerceptionParams | None = None
) -> ContactState:
    """`judge_contact` through the process-wide memo."""
    return _SHARED.judge(image, params)
