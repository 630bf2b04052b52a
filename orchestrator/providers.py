"""Provider profiles: URL and auth shape, how structured output is asked for, and known quirks.

Every profile speaks OpenAI chat completions; they differ in small, documented ways:

- openai: Bearer auth, `response_format: {"type": "json_schema", ...}`.
- azure: `api-key` header, URL `{base}/openai/deployments/{model}/chat/completions?api-version=V`.
- gemini-openai: Bearer auth on `.../v1beta/openai/`; errors come back as a JSON *list* of error
  objects, not one object.
- vllm: ignores the image `detail` field (we drop it); since v0.12 it takes
  `structured_outputs: {"json": schema}`, earlier versions `guided_json: schema`.
- ollama: may report 0 prompt tokens (we fall back to our estimate and flag it); structured output
  as `format: schema` (its native field) plus `response_format`, which its OpenAI layer honours
  from v0.5.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from .errors import ConfigError
from .schemas import AnswerSchema

__all__ = [
    "PROFILES",
    "ProviderError",
    "ProviderProfile",
    "Usage",
    "get_profile",
    "parse_error_body",
    "parse_usage",
]

StructuredMode = Literal["response_format", "structured_outputs", "guided_json", "format", "none"]
AuthMode = Literal["bearer", "api-key", "none"]


@dataclass(frozen=True)
class ProviderError:
    """An error body, normalised: Gemini's list and OpenAI's object both end up here."""

    message: str
    code: str | None = None
    type: str | None = None


@dataclass(frozen=True)
class Usage:
    prompt_tokens: int
    completion_tokens: int
    prompt_estimated: bool = False  # the endpoint reported no prompt tokens; ours were used

    @property
    def total_tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens


@dataclass(frozen=True)
class ProviderProfile:
    name: str
    auth: AuthMode = "bearer"
    structured: StructuredMode = "response_format"
    supports_detail: bool = True
    default_key_env: str | None = None
    api_version: str | None = None  # Azure's api-version query parameter
    key_required: bool = True

    def url(self, base_url: str, model: str) -> str:
        base = base_url.rstrip("/")
        if self.name == "azure":
            if not self.api_version:
                raise ConfigError("api_version", "azure needs an api-version")
            if base.endswith("/openai"):
                base = base[: -len("/openai")]
            return (
                f"{base}/openai/deployments/{model}/chat/completions?api-version={self.api_version}"
            )
        return f"{base}/chat/completions"

    def headers(self, api_key: str | None) -> dict[str, str]:
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if api_key:
            if self.auth == "api-key":
                headers["api-key"] = api_key
            elif self.auth == "bearer":
                headers["Authorization"] = f"Bearer {api_key}"
        return headers

    def build_body(
        self,
        messages: list[dict[str, Any]],
        *,
        model: str,
        decoding: Any,
        schema: AnswerSchema[Any] | None,
    ) -> dict[str, Any]:
        body: dict[str, Any] = {"model": model, "messages": messages, **decoding.to_body()}
        if schema is not None:
            body.update(self.structured_fields(schema))
        return body

    def structured_fields(self, schema: AnswerSchema[Any]) -> dict[str, Any]:
        json_schema = dict(schema.json_schema)
        response_format = {
            "type": "json_schema",
            "json_schema": {"name": schema.name, "strict": True, "schema": json_schema},
        }
        if self.structured == "response_format":
            return {"response_format": response_format}
        if self.structured == "structured_outputs":
            return {"structured_outputs": {"json": json_schema}}
        if self.structured == "guided_json":
            return {"guided_json": json_schema}
        if self.structured == "format":
            return {"format": json_schema, "response_format": response_format}
        return {}

    def __repr__(self) -> str:
        return f"ProviderProfile({self.name!r}, structured={self.structured})"


PROFILES: Mapping[str, ProviderProfile] = {
    "openai": ProviderProfile("openai", default_key_env="OPENAI_API_KEY"),
    "azure": ProviderProfile(
        "azure", auth="api-key", default_key_env="AZURE_OPENAI_API_KEY", api_version="2024-10-21"
    ),
    "gemini-openai": ProviderProfile("gemini-openai", default_key_env="GEMINI_API_KEY"),
    "vllm": ProviderProfile(
        "vllm", structured="structured_outputs", supports_detail=False, key_required=False
    ),
    "ollama": ProviderProfile("ollama", structured="format", key_required=False),
    # Any other OpenAI-shaped server that needs no key: the simulated VLM, llama.cpp, LM Studio.
    "local": ProviderProfile("local", key_required=False),
}


def _version_tuple(version: str) -> tuple[int, ...]:
    parts: list[int] = []
    for piece in version.split(".")[:3]:
        digits = "".join(ch for ch in piece if ch.isdigit())
        parts.append(int(digits) if digits else 0)
    return tuple(parts)


def get_profile(
    name: str, *, api_version: str | None = None, server_version: str | None = None
) -> ProviderProfile:
    """The profile named `name`; `api_version` overrides Azure's, `server_version` picks vLLM's
    structured-output form (`guided_json` before 0.12, `structured_outputs` from 0.12)."""
    if name not in PROFILES:
        raise ConfigError("provider", f"{name!r} is not one of {sorted(PROFILES)}")
    profile = PROFILES[name]
    changes: dict[str, Any] = {}
    if api_version is not None:
        changes["api_version"] = api_version
    if server_version is not None and name == "vllm":
        old = _version_tuple(server_version) < (0, 12)
        changes["structured"] = "guided_json" if old else "structured_outputs"
    if not changes:
        return profile
    from dataclasses import replace

    return replace(profile, **changes)


def parse_error_body(text: str) -> ProviderError:
    """Normalise an error body: `{"error": {...}}`, Gemini's `[{"error": {...}}, ...]`, or text."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, TypeError):
        snippet = (text or "").strip().replace("\n", " ")[:200]
        return ProviderError(message=snippet or "(empty body)")
    if isinstance(data, list):
        # Gemini: a list of error objects; the first carries the cause.
        data = next((d for d in data if isinstance(d, dict)), {})
    if isinstance(data, dict) and isinstance(data.get("error"), dict | str):
        data = data["error"]
    if isinstance(data, str):
        return ProviderError(message=data)
    if not isinstance(data, dict):
        return ProviderError(message=str(data)[:200])
    code = data.get("code", data.get("status"))
    kind = data.get("type", data.get("status"))
    return ProviderError(
        message=str(data.get("message", "") or json.dumps(data)[:200]),
        code=None if code is None else str(code),
        type=None if kind is None else str(kind),
    )


def parse_usage(usage: Any, *, estimated_prompt: int, estimated_completion: int) -> Usage:
    """Read `usage`; a missing or 0 prompt count (Ollama does this) falls back to our estimate."""
    prompt: Any = None
    completion: Any = None
    if isinstance(usage, dict):
        prompt = usage.get("prompt_tokens")
        completion = usage.get("completion_tokens")
    estimated = False
    if not isinstance(prompt, int) or isinstance(prompt, bool) or prompt <= 0:
        prompt, estimated = estimated_prompt, True
    if not isinstance(completion, int) or isinstance(completion, bool) or completion < 0:
        completion = estimated_completion
    return Usage(prompt_tokens=prompt, completion_tokens=completion, prompt_estimated=estimated)
