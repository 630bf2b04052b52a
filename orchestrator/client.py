"""One-attempt chat-completions client over a single aiohttp session per run.

`ChatClient.post` sends one request and returns a `ChatResponse`, or raises `AttemptError`
classified for the retry loop (retryable or not, possibly billed or not, the server's wait).
It never retries by itself. The API key is read from the environment variable the profile or
the config names, kept in a `Secret`, and sent only in the auth header.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import aiohttp

from .errors import AttemptError, ConfigError
from .providers import ProviderProfile, Usage, parse_error_body, parse_usage
from .retry import is_retryable_status, parse_retry_after
from .tokens import TokenEstimate

__all__ = ["ChatClient", "ChatResponse", "Secret", "Timeouts", "read_api_key"]


@dataclass(frozen=True)
class Timeouts:
    """aiohttp.ClientTimeout fields, in seconds; every one is set, none is left infinite."""

    total: float = 120.0
    connect: float = 10.0
    sock_read: float = 90.0

    def client_timeout(self) -> aiohttp.ClientTimeout:
        return aiohttp.ClientTimeout(
            total=self.total,
            connect=self.connect,
            sock_connect=self.connect,
            sock_read=self.sock_read,
        )


class Secret:
    """A string that never shows itself in repr(), str() or f-strings."""

    __slots__ = ("_value",)

    def __init__(self, value: str) -> None:
        self._value = value

    def reveal(self) -> str:
        return self._value

    def __repr__(self) -> str:
        return "Secret('***')"

    __str__ = __repr__

    def __format__(self, spec: str) -> str:
        return repr(self)

    def __bool__(self) -> bool:
        return bool(self._value)


def read_api_key(profile: ProviderProfile, api_key_env: str | None) -> Secret | None:
    """The key from the named variable (or the profile's default); errors name the variable only."""
    name = api_key_env or profile.default_key_env
    if not name:
        return None
    value = os.environ.get(name)
    if not value:
        if api_key_env or profile.key_required:
            raise ConfigError(
                "api_key_env", f"environment variable {name} is not set (provider {profile.name})"
            )
        return None
    return Secret(value)


@dataclass(frozen=True)
class ChatResponse:
    text: str | None
    usage: Usage
    status: int
    headers: Mapping[str, str] = field(repr=False)
    finish_reason: str | None = None
    model: str | None = None


def _message_text(message: Any) -> str | None:
    content = message.get("content") if isinstance(message, dict) else None
    if isinstance(content, list):  # some servers return content parts even for text
        return "".join(p.get("text", "") for p in content if isinstance(p, dict)) or None
    return content if isinstance(content, str) else None


class ChatClient:
    """An async context manager: the session is created inside the running loop on enter and
    closed on exit, so one run shares one connection pool."""

    def __init__(
        self,
        base_url: str,
        model: str,
        profile: ProviderProfile,
        *,
        api_key_env: str | None = None,
        timeouts: Timeouts | None = None,
        connections: int = 100,
        wall_now: Callable[[], float] = time.time,
    ) -> None:
        self.base_url = base_url
        self.model = model
        self.profile = profile
        self.url = profile.url(base_url, model)
        self.timeouts = timeouts or Timeouts()
        self.connections = connections
        self._api_key_env = api_key_env
        self._key: Secret | None = None
        self._headers: dict[str, str] = {}
        self._session: aiohttp.ClientSession | None = None
        self._wall_now = wall_now

    async def __aenter__(self) -> ChatClient:
        self._key = read_api_key(self.profile, self._api_key_env)
        self._headers = self.profile.headers(self._key.reveal() if self._key else None)
        connector = aiohttp.TCPConnector(limit=self.connections, limit_per_host=self.connections)
        self._session = aiohttp.ClientSession(
            connector=connector, timeout=self.timeouts.client_timeout(), raise_for_status=False
        )
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

    async def close(self) -> None:
        if self._session is not None:
            session, self._session = self._session, None
            await session.close()

    @property
    def session(self) -> aiohttp.ClientSession:
        if self._session is None:
            raise RuntimeError("ChatClient: use it as `async with ChatClient(...)`")
        return self._session

    async def post(self, body: Mapping[str, Any] | bytes, estimate: TokenEstimate) -> ChatResponse:
        """Send one chat-completions request; see the module docstring for the error contract."""
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        try:
            async with self.session.post(self.url, data=data, headers=self._headers) as resp:
                raw = await resp.read()
                status = resp.status
                headers = {k.lower(): v for k, v in resp.headers.items()}
        except aiohttp.ClientConnectorError as exc:
            # Never connected: nothing reached the provider, so nothing was billed.
            raise AttemptError("connect", _describe(exc), retryable=True, billed=False) from None
        except aiohttp.ConnectionTimeoutError as exc:
            raise AttemptError("connect", _describe(exc), retryable=True, billed=False) from None
        except TimeoutError as exc:  # asyncio.TimeoutError is this since 3.11
            raise AttemptError("timeout", _describe(exc), retryable=True, billed=True) from None
        except aiohttp.ClientError as exc:
            # Dropped or reset after sending: the provider may have processed it.
            raise AttemptError("transport", _describe(exc), retryable=True, billed=True) from None
        except ConnectionError as exc:
            raise AttemptError("transport", _describe(exc), retryable=True, billed=True) from None

        if status != 200:
            error = parse_error_body(raw.decode("utf-8", errors="replace"))
            retryable = is_retryable_status(status)
            raise AttemptError(
                "status",
                error.message,
                status=status,
                retryable=retryable,
                billed=False,
                retry_after=parse_retry_after(headers, self._wall_now) if retryable else None,
                headers=headers,
            )
        try:
            payload = json.loads(raw)
            choice = payload["choices"][0]
            message = choice["message"]
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, IndexError, TypeError) as exc:
            # A 200 with a broken body is transient (a proxy cut it, a server bug) but was billed.
            raise AttemptError(
                "malformed",
                f"200 with an unreadable body ({type(exc).__name__})",
                retryable=True,
                billed=True,
                headers=headers,
            ) from None
        usage = parse_usage(
            payload.get("usage") if isinstance(payload, dict) else None,
            estimated_prompt=estimate.prompt,
            estimated_completion=estimate.completion,
        )
        return ChatResponse(
            text=_message_text(message),
            usage=usage,
            status=status,
            headers=headers,
            finish_reason=choice.get("finish_reason") if isinstance(choice, dict) else None,
            model=payload.get("model") if isinstance(payload, dict) else None,
        )

    def __repr__(self) -> str:
        return f"ChatClient(url={self.url!r}, model={self.model!r}, profile={self.profile.name!r})"


def _describe(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return f"{type(exc).__name__}: {text}"[:300]
