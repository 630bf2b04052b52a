"""Keep freed NumPy buffers in the heap instead of returning them to the OS.

The renderer allocates and frees many frame-sized temporaries. glibc hands buffers above its mmap
threshold back to the kernel at once, so each new temporary page-faults its memory again; on the
virtual machines this project runs on, that fault cost dominated the arithmetic (measured: a
frame's background 3x slower). Raising the thresholds keeps the pages in the process.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3

_done = False


def keep_freed_memory() -> None:
    """Tune glibc malloc once per process; a no-op elsewhere."""
    global _done
    if _done or not sys.platform.startswith("linux"):
        return
    _done = True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, 64 << 20)
        libc.mallopt(_M_TRIM_THRESHOLD, 512 << 20)
        libc.mallopt(_M_TOP_PAD, 64 << 20)
    except (OSError, AttributeError):
        pass  # not glibc: keep the allocator's defaults
