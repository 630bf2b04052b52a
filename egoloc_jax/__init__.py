"""EgoLoc-JAX: zero-shot temporal interaction localization in egocentric RGB-D video.

`localize(clip, vlm=...)` handles one clip; `run_corpus(corpus, out, vlm=..., options=...)` a whole
corpus, resumably. `VLMEndpoint` says where the VLM is (the simulated one by default), and
`RunOptions` and `MethodConfig` hold the options. They load on first use, so `import egoloc_jax`
stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "localize": "egoloc_jax.api",
    "run_corpus": "egoloc_jax.api",
    "RunOptions": "egoloc_jax.pipeline.runner",
    "RunSummary": "egoloc_jax.pipeline.runner",
    "VLMEndpoint": "egoloc_jax.pipeline.runner",
    "MethodConfig": "egoloc_jax.pipeline.config",
}

__all__ = [
    "MethodConfig",
    "RunOptions",
    "RunSummary",
    "VLMEndpoint",
    "__version__",
    "localize",
    "run_corpus",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'egoloc_jax' has no attribute {name!r}")
