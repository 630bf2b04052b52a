"""Versioned text prompts of the three VLM roles and their answer schemas (docs/visual_prompts.md)."""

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
from egoloc_jax.prompts.schemas import (
    CHECKER_SCHEMA,
    DISCRIMINATOR_SCHEMA,
    LOCALIZER_SCHEMA,
    contract_role,
    schema_for,
)

__all__ = [
    "CHECKER_SCHEMA",
    "DISCRIMINATOR_SCHEMA",
    "LOCALIZER_SCHEMA",
    "PLACEHOLDERS",
    "ROLES",
    "TRANSITIONS",
    "Prompt",
    "PromptError",
    "available_versions",
    "contract_role",
    "load_prompt",
    "parse_prompt",
    "schema_for",
]
