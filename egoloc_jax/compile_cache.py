"""JAX's persistent compilation cache, so each kernel shape compiles once per machine.

The motion stage compiles one function per (length bucket, image size, fps, mode); on a small CPU
that takes tens of seconds. With the cache, a second run, a resumed run or another process with
the same shapes loads the compiled code from disk instead.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["default_cache_dir", "enable_compilation_cache"]


def default_cache_dir() -> Path:
    """EGOLOC_JAX_CACHE, else $XDG_CACHE_HOME/egoloc-jax/xla, else ~/.cache/egoloc-jax/xla."""
    if os.environ.get("EGOLOC_JAX_CACHE"):
        return Path(os.environ["EGOLOC_JAX_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "egoloc-jax" / "xla"


def enable_compilation_cache(path: str | os.PathLike[str] | None = None) -> Path | None:
    """Turn the cache on (unless JAX_COMPILATION_CACHE_DIR already chose a folder); return its folder.

    Set EGOLOC_JAX_CACHE=off to leave it off. A folder that cannot be created leaves it off too.
    """
    if os.environ.get("EGOLOC_JAX_CACHE", "").lower() == "off":
        return None
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return Path(os.environ["JAX_COMPILATION_CACHE_DIR"])
    folder = Path(path) if path is not None else default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if "jax" in sys.modules:
        import jax

        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    else:
        # JAX reads these when it is first imported; commands that never import it pay nothing.
        os.environ["JAX_COMPILATION_CACHE_DIR"] = str(folder)
        os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
    return folder
