"""Versioned text prompts of the three VLM roles (docs/visual_prompts.md); the answer schemas are the
orchestrator's (egoloc_jax.orchestrator.schemas)."""

from egoloc_jax.prompts.loader import (
    PLACEHOLDERS,
    ROLES,
    TRANSITIONS,
    Prompt,
    PromptError,
    available_versions,
    load_prompt,
    parse_prompt,
)

__all__ = [
    "PLACEHOLDERS",
    "ROLES",
    "TRANSITIONS",
    "Prompt",
    "PromptError",
    "available_versions",
    "load_prompt",
    "parse_prompt",
]
