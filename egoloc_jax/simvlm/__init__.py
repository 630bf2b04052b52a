"""The simulated VLM: an OpenAI-compatible chat-completions server on 127.0.0.1 that judges hand-object
contact from the pixels it is sent, with seeded errors, GPT-4o-like usage, rate limits and faults.

Figures obtained with it measure the pipeline around it, not GPT-4o (docs/simvlm.md).
"""

from egoloc_jax.simvlm.config import SimVLMConfig, SimVLMConfigError
from egoloc_jax.simvlm.errors import ErrorModel
from egoloc_jax.simvlm.judge import Judgement, judge_request, localize
from egoloc_jax.simvlm.perception import (
    ContactState,
    PerceptionParams,
    classify_pixels,
    judge_contact,
)
from egoloc_jax.simvlm.ratelimit import SlidingWindowLimiter
from egoloc_jax.simvlm.request import ParsedRequest, RequestError, content_hash, parse_request
from egoloc_jax.simvlm.requestlog import (
    RequestLog,
    answered_counts,
    max_window_count,
    read_log,
    repeated_answers,
)
from egoloc_jax.simvlm.server import BackgroundSimVLM, ServerStats, SimVLMServer
from egoloc_jax.simvlm.usage import image_tokens, prompt_tokens

__all__ = [
    "BackgroundSimVLM",
    "ContactState",
    "ErrorModel",
    "Judgement",
    "ParsedRequest",
    "PerceptionParams",
    "RequestError",
    "RequestLog",
    "ServerStats",
    "SimVLMConfig",
    "SimVLMConfigError",
    "SimVLMServer",
    "SlidingWindowLimiter",
    "answered_counts",
    "classify_pixels",
    "content_hash",
    "image_tokens",
    "judge_contact",
    "judge_request",
    "localize",
    "max_window_count",
    "parse_request",
    "prompt_tokens",
    "read_log",
    "repeated_answers",
]
