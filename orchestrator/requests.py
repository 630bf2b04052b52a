"""Typed VLM requests: what the pipeline hands to the orchestrator.

A request is frozen and content-addressed: `cache_key(model)` hashes everything that can change
the answer (image hashes, prompt id and version, model, decoding parameters, schema, trial index,
role, texts) and nothing that cannot (priority, clip id, metadata, endpoint, credentials).
"""

from __future__ import annotations

import base64
import hashlib
import json
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from .schemas import (
    CHECKER_SCHEMA,
    DISCRIMINATOR_SCHEMA,
    LOCALIZER_SCHEMA,
    AnswerSchema,
)
from .tokens import TokenEstimate, image_size, image_tokens, sniff_mime, text_tokens

if TYPE_CHECKING:
    from .providers import ProviderProfile

__all__ = [
    "CACHE_KEY_VERSION",
    "DEFAULT_PRIORITIES",
    "DecodingParams",
    "ImagePart",
    "Role",
    "VLMRequest",
    "default_schema",
]

# Bump when the key's composition changes, so old cache rows are never served for new semantics.
CACHE_KEY_VERSION = "egoloc-vlm-key/1"


class Role(StrEnum):
    DISCRIMINATOR = "discriminator"
    LOCALIZER = "localizer"
    CHECKER = "checker"


# Follow-up calls of clips already in flight go first, so bulk discriminator calls cannot starve
# them (a clip holds its state, and often a frame buffer, until its checker answers).
DEFAULT_PRIORITIES: Mapping[Role, int] = MappingProxyType(
    {Role.CHECKER: 30, Role.LOCALIZER: 20, Role.DISCRIMINATOR: 10}
)

_DETAILS = ("low", "high", "auto")

# Stand-ins for the data URLs while the body is JSON-encoded; the base64 text is then spliced in
# as bytes. Base64 never needs JSON escaping, and json.dumps scanning a few hundred kB of it per
# request was most of the client's CPU time. The nonce keeps user text from ever matching.
_PLACEHOLDER = "@egoloc-image-{}-" + secrets.token_hex(8) + "@"


def default_schema(role: Role) -> AnswerSchema[Any]:
    return {
        Role.DISCRIMINATOR: DISCRIMINATOR_SCHEMA,
        Role.LOCALIZER: LOCALIZER_SCHEMA,
        Role.CHECKER: CHECKER_SCHEMA,
    }[Role(role)]


@dataclass(frozen=True)
class ImagePart:
    """One encoded image (JPEG or PNG bytes) with its hash; the bytes never enter a repr."""

    data: bytes = field(repr=False)
    mime: str = ""
    detail: str = "high"
    sha256: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.data, bytes | bytearray) or not self.data:
            raise TypeError("ImagePart.data: expected non-empty encoded image bytes")
        if self.detail not in _DETAILS:
            raise ValueError(f"ImagePart.detail: {self.detail!r} is not one of {list(_DETAILS)}")
        digest = hashlib.sha256(self.data).hexdigest()
        if self.sha256 and self.sha256 != digest:
            raise ValueError("ImagePart.sha256: does not match the bytes given")
        object.__setattr__(self, "sha256", digest)
        if not self.mime:
            object.__setattr__(self, "mime", sniff_mime(bytes(self.data)))

    @cached_property
    def data_url_bytes(self) -> bytes:
        """The base64 data URL, encoded once per part (a grid resent in round two reuses it)."""
        return b"data:" + self.mime.encode("ascii") + b";base64," + base64.b64encode(self.data)

    def data_url(self) -> str:
        return self.data_url_bytes.decode("ascii")

    def size(self) -> tuple[int, int]:
        return image_size(bytes(self.data), field=f"ImagePart(sha256={self.sha256[:12]}).data")

    def tokens(self) -> int:
        if self.detail == "low":
            return 85
        width, height = self.size()
        return image_tokens(width, height, self.detail)


@dataclass(frozen=True)
class DecodingParams:
    temperature: float = 0.0
    max_tokens: int = 300
    seed: int | None = None
    top_p: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.max_tokens, int) or self.max_tokens < 1:
            raise ValueError(
                f"DecodingParams.max_tokens: must be a positive int, got {self.max_tokens!r}"
            )
        if self.temperature < 0:
            raise ValueError(f"DecodingParams.temperature: must be >= 0, got {self.temperature!r}")

    def to_body(self) -> dict[str, Any]:
        """The body fields they become; unset ones are left out so the endpoint's defaults apply."""
        body: dict[str, Any] = {"temperature": self.temperature, "max_tokens": self.max_tokens}
        if self.seed is not None:
            body["seed"] = self.seed
        if self.top_p is not None:
            body["top_p"] = self.top_p
        return body


@dataclass(frozen=True, eq=False)
class VLMRequest:
    """One chat-completions exchange for one role.

    The user message's content is `user_texts` (in order) followed by `images` (in order); the
    system message is `system_text`. `metadata` is echoed back on the result (anchor, frames
    shown) and never enters the cache key.
    """

    role: Role
    images: tuple[ImagePart, ...]
    system_text: str
    user_texts: tuple[str, ...]
    prompt_id: str
    prompt_version: str
    schema: AnswerSchema[Any] | None = None
    decoding: DecodingParams = DecodingParams()
    trial: int = 0
    priority: int | None = None
    clip_id: str = ""
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "role", Role(self.role))
        object.__setattr__(self, "images", tuple(self.images))
        if isinstance(self.user_texts, str):
            object.__setattr__(self, "user_texts", (self.user_texts,))
        else:
            object.__setattr__(self, "user_texts", tuple(self.user_texts))
        for i, img in enumerate(self.images):
            if not isinstance(img, ImagePart):
                raise TypeError(
                    f"VLMRequest.images[{i}]: expected ImagePart, got {type(img).__name__}"
                )
        if not self.prompt_id or not self.prompt_version:
            raise ValueError("VLMRequest.prompt_id/prompt_version: both are required (cache keys)")
        if self.schema is None:
            object.__setattr__(self, "schema", default_schema(self.role))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    @property
    def answer_schema(self) -> AnswerSchema[Any]:
        assert self.schema is not None  # set in __post_init__
        return self.schema

    def effective_priority(self, table: Mapping[Role, int] = DEFAULT_PRIORITIES) -> int:
        return self.priority if self.priority is not None else table[self.role]

    def cache_key(self, model: str) -> str:
        """sha256 hex over everything that can change the answer; see the module docstring."""
        material = {
            "v": CACHE_KEY_VERSION,
            "role": self.role.value,
            "model": model,
            "prompt": [self.prompt_id, self.prompt_version],
            "images": [[img.sha256, img.mime, img.detail] for img in self.images],
            "texts": [self.system_text, *self.user_texts],
            "decoding": self.decoding.to_body(),
            "schema": self.answer_schema.canonical(),
            "trial": self.trial,
        }
        blob = json.dumps(material, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()

    def messages(
        self, *, include_detail: bool = True, _placeholders: bool = False
    ) -> list[dict[str, Any]]:
        content: list[dict[str, Any]] = [{"type": "text", "text": t} for t in self.user_texts]
        for i, img in enumerate(self.images):
            url: dict[str, Any] = {
                "url": _PLACEHOLDER.format(i) if _placeholders else img.data_url()
            }
            if include_detail:
                url["detail"] = img.detail
            content.append({"type": "image_url", "image_url": url})
        return [
            {"role": "system", "content": self.system_text},
            {"role": "user", "content": content},
        ]

    def estimate_tokens(self) -> TokenEstimate:
        prompt = text_tokens([self.system_text, *self.user_texts])
        prompt += sum(img.tokens() for img in self.images)
        return TokenEstimate(prompt=prompt, completion=self.decoding.max_tokens)

    def chat_body(self, profile: ProviderProfile, model: str) -> dict[str, Any]:
        """The JSON body for `profile`'s chat-completions endpoint."""
        return profile.build_body(
            self.messages(include_detail=profile.supports_detail),
            model=model,
            decoding=self.decoding,
            schema=self.answer_schema,
        )

    def encode_body(
        self,
        profile: ProviderProfile,
        model: str,
        extra_messages: tuple[Mapping[str, Any], ...] = (),
    ) -> bytes:
        """`chat_body` (plus `extra_messages`) as JSON bytes, built without JSON-scanning the
        base64 images: `json.loads(encode_body(p, m)) == chat_body(p, m)`."""
        body = profile.build_body(
            self.messages(include_detail=profile.supports_detail, _placeholders=True),
            model=model,
            decoding=self.decoding,
            schema=self.answer_schema,
        )
        body["messages"].extend(dict(m) for m in extra_messages)
        raw = json.dumps(body, separators=(",", ":")).encode()
        pieces: list[bytes] = []
        pos = 0
        for i, img in enumerate(self.images):
            marker = _PLACEHOLDER.format(i).encode()
            at = raw.index(marker, pos)
            pieces += [raw[pos:at], img.data_url_bytes]
            pos = at + len(marker)
        pieces.append(raw[pos:])
        return b"".join(pieces)  # one copy of the image text, not one per image

    def to_batch_line(self, model: str, profile: ProviderProfile | None = None) -> dict[str, Any]:
        """One line of the OpenAI batch input format; `custom_id` is the cache key."""
        if profile is None:
            from .providers import get_profile

            profile = get_profile("openai")
        return {
            "custom_id": self.cache_key(model),
            "method": "POST",
            "url": "/v1/chat/completions",
            "body": self.chat_body(profile, model),
        }

    def __repr__(self) -> str:
        return (
            f"VLMRequest(role={self.role.value}, clip_id={self.clip_id!r}, trial={self.trial}, "
            f"prompt={self.prompt_id}@{self.prompt_version}, images={len(self.images)})"
        )
