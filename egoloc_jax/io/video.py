"""Decoding primitives of the clip format: image files, `rgb.mp4`, and the shared decode pool.

Everything here raises ClipFormatError naming the file, so that a corrupt frame never reaches the
pipeline as grey pixels. OpenCV releases the GIL while it decodes, so a thread pool scales.
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from egoloc_jax.io.types import ClipFormatError

__all__ = [
    "SHARED_FRAME_CACHE",
    "FrameCache",
    "VideoFrames",
    "decode_depth_bytes",
    "decode_pool",
    "decode_rgb_bytes",
    "image_structure_problem",
    "map_in_pool",
]

_POOL_PREFIX = "egoloc-decode"
_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()
_pool_pid = os.getpid()

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SOI = b"\xff\xd8"
JPEG_EOI = b"\xff\xd9"

T = TypeVar("T")
R = TypeVar("R")


def _forget_pool_after_fork() -> None:
    # A forked child (ProcessPoolExecutor on Linux) inherits the pool object but not its
    # threads: tasks sent to it would never run. The child builds its own on first use.
    global _pool, _pool_lock, _pool_pid
    _pool, _pool_lock, _pool_pid = None, threading.Lock(), os.getpid()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_after_fork)


def decode_pool() -> ThreadPoolExecutor:
    """The process-wide decode pool, created on first use with one worker per CPU."""
    global _pool, _pool_pid
    with _pool_lock:
        if _pool is None or _pool_pid != os.getpid():
            _pool_pid = os.getpid()
            _pool = ThreadPoolExecutor(
                max_workers=max(2, os.cpu_count() or 2), thread_name_prefix=_POOL_PREFIX
            )
        return _pool


def map_in_pool(fn: Callable[[T], R], items: Iterable[T], pool: Executor | None = None) -> list[R]:
    """`[fn(x) for x in items]`, run in `pool` (default: the shared decode pool).

    A call made from inside one of the shared pool's own workers runs inline: waiting there on
    tasks queued behind it could deadlock a saturated pool.
    """
    items = list(items)
    if len(items) <= 1 or (
        pool is None and threading.current_thread().name.startswith(_POOL_PREFIX)
    ):
        return [fn(x) for x in items]
    return list((pool or decode_pool()).map(fn, items))


def image_structure_problem(data: bytes, ext: str) -> str | None:
    """Why `data` is not a complete PNG or JPEG file, or None.

    Decoders may hand back a partial image from a truncated file, so we check the container
    itself: a PNG's chunks must run to an IEND chunk, a JPEG must end with its EOI marker.
    """
    ext = ext.lower().lstrip(".")
    if ext == "png":
        if not data.startswith(PNG_SIGNATURE):
            return "not a PNG file (bad signature)"
        pos = len(PNG_SIGNATURE)
        while True:
            if pos + 8 > len(data):
                return f"truncated PNG: file ends at byte {len(data)} before the IEND chunk"
            length = int.from_bytes(data[pos : pos + 4], "big")
            kind = data[pos + 4 : pos + 8]
            end = pos + 12 + length
            if end > len(data):
                return (
                    f"truncated PNG: chunk {kind.decode('latin-1')!r} needs {end} bytes, "
                    f"file has {len(data)}"
                )
            if kind == b"IEND":
                return None
            pos = end
    if ext in ("jpg", "jpeg"):
        if not data.startswith(JPEG_SOI):
            return "not a JPEG file (no SOI marker)"
        # Some writers pad after EOI; padding bytes are not image data.
        if not data.rstrip(b"\x00\r\n").endswith(JPEG_EOI):
            return "truncated JPEG: no EOI marker at the end of the file"
        return None
    return f"unsupported image extension {ext!r}"


def _imdecode(data: bytes, flags: int) -> np.ndarray | None:
    import cv2

    return cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags)


def decode_rgb_bytes(data: bytes, ext: str, file: str, *, size: tuple[int, int]) -> np.ndarray:
    """Decode one RGB frame file to uint8 [H, W, 3] in RGB order; `size` is (height, width)."""
    import cv2

    problem = image_structure_problem(data, ext)
    if problem is not None:
        raise ClipFormatError(file, "image", problem)
    bgr = _imdecode(data, cv2.IMREAD_COLOR)
    if bgr is None:
        raise ClipFormatError(file, "image", "corrupt image: OpenCV cannot decode it")
    if bgr.shape[:2] != size:
        raise ClipFormatError(
            file, "size", f"frame is {bgr.shape[1]}x{bgr.shape[0]}, meta says {size[1]}x{size[0]}"
        )
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def decode_depth_bytes(data: bytes, file: str, *, size: tuple[int, int]) -> np.ndarray:
    """Decode one depth PNG to its raw uint16 [H, W] values; `size` is (height, width)."""
    import cv2

    problem = image_structure_problem(data, "png")
    if problem is not None:
        raise ClipFormatError(file, "image", problem)
    raw = _imdecode(data, cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise ClipFormatError(file, "image", "corrupt PNG: OpenCV cannot decode it")
    if raw.ndim != 2:
        raise ClipFormatError(
            file, "channels", f"depth must be single channel, got {raw.shape[2]} channels"
        )
    if raw.dtype != np.uint16:
        raise ClipFormatError(file, "dtype", f"depth must be uint16, got {raw.dtype}")
    if raw.shape != size:
        raise ClipFormatError(
            file, "size", f"depth is {raw.shape[1]}x{raw.shape[0]}, meta says {size[1]}x{size[0]}"
        )
    return raw


class FrameCache:
    """A thread-safe LRU of decoded frames under one byte budget, shared by many videos.

    One budget for the process, not one per video: a corpus run keeps thousands of clips in
    flight, and a per-video cache would multiply its memory by that number.
    """

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._frames: OrderedDict[tuple[str, int], np.ndarray] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: tuple[str, int]) -> np.ndarray | None:
        with self._lock:
            frame = self._frames.get(key)
            if frame is not None:
                self._frames.move_to_end(key)
            return frame

    def put(self, key: tuple[str, int], frame: np.ndarray) -> None:
        if frame.nbytes > self.max_bytes:
            return
        frame.flags.writeable = False  # shared: a caller must copy before writing
        with self._lock:
            old = self._frames.pop(key, None)
            if old is not None:
                self._bytes -= old.nbytes
            self._frames[key] = frame
            self._bytes += frame.nbytes
            while self._bytes > self.max_bytes:
                _, dropped = self._frames.popitem(last=False)
                self._bytes -= dropped.nbytes

    def drop(self, prefix: str) -> None:
        """Forget every frame of the video named `prefix`."""
        with self._lock:
            for key in [k for k in self._frames if k[0] == prefix]:
                self._bytes -= self._frames.pop(key).nbytes

    @property
    def nbytes(self) -> int:
        return self._bytes


# 512 MiB holds about 110 frames of 1440x1080, or 580 of 640x480.
SHARED_FRAME_CACHE = FrameCache(512 * 2**20)


def _reset_cache_after_fork() -> None:
    # A lock held by another thread at fork time would stay held forever in the child.
    SHARED_FRAME_CACHE.__init__(SHARED_FRAME_CACHE.max_bytes)


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_cache_after_fork)


class VideoFrames:
    """Frames of one `rgb.mp4`, decoded with OpenCV, with a bounded cache.

    Seeking an mp4 means decoding forward from a key frame, so reads that move forward by a few
    frames decode on; only long jumps seek. Every decoded frame goes into `cache` (default: the
    process-wide SHARED_FRAME_CACHE), so that the crops and grids of nearby anchors do not decode
    the same frames again. One lock serialises the capture, which is not thread-safe.
    """

    # Forward jumps shorter than this decode on rather than seek.
    SEEK_THRESHOLD = 48

    def __init__(
        self,
        path: str | os.PathLike[str],
        file: str,
        *,
        size: tuple[int, int],
        cache: FrameCache | None = None,
    ) -> None:
        self.path = Path(path)
        self.file = file
        self.size = size
        self._cache = SHARED_FRAME_CACHE if cache is None else cache
        # The key holds the file's identity too: a rewritten video must not hit old frames.
        st = self.path.stat() if self.path.exists() else None
        self._key = f"{self.path.resolve()}:{st.st_mtime_ns if st else 0}:{st.st_size if st else 0}"
        self._lock = threading.Lock()
        self._cap = None
        self._next = 0  # index of the frame the next cap.read() returns

    def _open(self) -> Any:  # cv2.VideoCapture
        import cv2

        if self._cap is None:
            if not self.path.is_file():
                raise ClipFormatError(self.file, None, "no such file")
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise ClipFormatError(self.file, "video", "OpenCV cannot open the video")
            self._cap = cap
            self._next = 0
        return self._cap

    def _decode_next(self) -> np.ndarray | None:
        import cv2

        ok, bgr = self._open().read()
        if not ok:
            return None
        t = self._next
        self._next += 1
        if bgr.shape[:2] != self.size:
            raise ClipFormatError(
                self.file,
                "size",
                f"frame {t} is {bgr.shape[1]}x{bgr.shape[0]}, meta says "
                f"{self.size[1]}x{self.size[0]}",
            )
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        self._cache.put((self._key, t), rgb)
        return rgb

    def _seek(self, t: int) -> None:
        import cv2

        cap = self._open()
        cap.set(cv2.CAP_PROP_POS_FRAMES, t)
        self._next = round(cap.get(cv2.CAP_PROP_POS_FRAMES))
        if self._next > t:
            # The backend overshot; reopen and decode forward, which is always exact.
            cap.release()
            self._cap = None
            self._open()

    def read(self, t: int) -> np.ndarray:
        """Frame `t` as uint8 [H, W, 3] RGB, read-only: it is shared with the cache."""
        with self._lock:
            hit = self._cache.get((self._key, t))
            if hit is not None:
                return hit
            if t < self._next or t - self._next > self.SEEK_THRESHOLD:
                self._seek(t)
            while True:
                frame = self._decode_next()
                if frame is None:
                    raise ClipFormatError(
                        self.file, "num_frames", f"frame {t} is past the end of the video"
                    )
                if self._next - 1 == t:
                    return frame

    def read_many(self, indices: Sequence[int]) -> list[np.ndarray]:
        """Frames at `indices`, decoded in increasing order so that each is decoded at most once."""
        out: dict[int, np.ndarray] = {}
        for t in sorted(set(indices)):
            out[t] = self.read(t)
        return [out[t] for t in indices]

    def count_frames(self) -> int:
        """Decode the whole video from the start and count its frames (checks every frame)."""
        with self._lock:
            self._seek(0)
            if self._next != 0:
                raise ClipFormatError(self.file, "video", "cannot rewind the video")
            while self._decode_next() is not None:
                pass
            return self._next

    def close(self) -> None:
        with self._lock:
            if self._cap is not None:
                self._cap.release()
                self._cap = None
            self._cache.drop(self._key)
