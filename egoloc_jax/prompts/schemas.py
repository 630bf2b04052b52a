"""The answer JSON schemas of each role, as plain dicts (docs/vlm_contract.md, "Roles").

They are strict-mode schemas (every property required, no extra properties), ready to go into
`response_format = {"type": "json_schema", "json_schema": {"name": ROLE, "strict": true, "schema":
...}}`. The orchestrator wraps and adapts them per provider and validates answers against them.
"""

from __future__ import annotations

import copy
from typing import Any

__all__ = [
    "CHECKER_SCHEMA",
    "DISCRIMINATOR_SCHEMA",
    "LOCALIZER_SCHEMA",
    "contract_role",
    "schema_for",
]

DISCRIMINATOR_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "reasoning": {"type": "string"},
        "answer": {"type": "string", "enum": ["contact", "separation", "neither"]},
    },
    "required": ["reasoning", "answer"],
    "additionalProperties": False,
}

LOCALIZER_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "reasoning": {"type": "string"},
        # 1-based tile number; schema_for() adds the grid's maximum.
        "frame": {"type": "integer", "minimum": 1},
    },
    "required": ["reasoning", "frame"],
    "additionalProperties": False,
}

CHECKER_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "reasoning": {"type": "string"},
        "answer": {"type": "string", "enum": ["yes", "no"]},
    },
    "required": ["reasoning", "answer"],
    "additionalProperties": False,
}

_BY_ROLE = {
    "discriminator": DISCRIMINATOR_SCHEMA,
    "localizer": LOCALIZER_SCHEMA,
    "checker": CHECKER_SCHEMA,
}


def contract_role(role: str) -> str:
    """The contract's role name (the json_schema `name`): the second round is a `localizer`."""
    name = "localizer" if role == "localizer_second_round" else role
    if name not in _BY_ROLE:
        raise ValueError(
            f"role: expected one of {[*_BY_ROLE, 'localizer_second_round']}, got {role!r}"
        )
    return name


def schema_for(role: str, n_tiles: int | None = None) -> dict[str, Any]:
    """A fresh copy of `role`'s schema; the localizer's `frame` gets minimum 1, maximum `n_tiles`."""
    name = contract_role(role)
    schema = copy.deepcopy(_BY_ROLE[name])
    if name == "localizer":
        if isinstance(n_tiles, bool) or not isinstance(n_tiles, int) or n_tiles < 1:
            raise ValueError(
                f"n_tiles: the localizer's schema needs the tile count >= 1, got {n_tiles!r}"
            )
        schema["properties"]["frame"]["maximum"] = n_tiles
    return schema
