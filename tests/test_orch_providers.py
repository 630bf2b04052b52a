"""One test per provider quirk, the request body shape per provider, and the API key's secrecy."""

from __future__ import annotations

import json
import logging
from typing import Any

import pytest
from egoloc_jax.orchestrator import (
    ConfigError,
    FakeClock,
    ImagePart,
    Orchestrator,
    OrchestratorConfig,
    RequestFailed,
    Role,
    VLMRequest,
    get_profile,
    parse_error_body,
)
from egoloc_jax.orchestrator.client import ChatClient
from egoloc_jax.orchestrator.testserver import Fault, FaultServer, tiny_png


def request(**kw: Any) -> VLMRequest:
    return VLMRequest(
        role=Role.CHECKER,
        images=(ImagePart(tiny_png(32, 32, 9), detail="high"),),
        system_text="sys",
        user_texts=("Target transition: contact\nLayout: one frame",),
        prompt_id="checker",
        prompt_version="2",
        **kw,
    )


def image_url(body: dict[str, Any]) -> dict[str, Any]:
    return body["messages"][1]["content"][1]["image_url"]


def test_openai_body_shape() -> None:
    body = request().chat_body(get_profile("openai"), "gpt-4o")
    assert body["model"] == "gpt-4o"
    assert [m["role"] for m in body["messages"]] == ["system", "user"]
    assert body["messages"][1]["content"][0] == {
        "type": "text",
        "text": "Target transition: contact\nLayout: one frame",
    }
    url = image_url(body)
    assert url["url"].startswith("data:image/png;base64,") and url["detail"] == "high"
    rf = body["response_format"]
    assert rf["type"] == "json_schema" and rf["json_schema"]["name"] == "checker"
    assert rf["json_schema"]["strict"] is True
    assert rf["json_schema"]["schema"]["properties"]["answer"]["enum"] == ["yes", "no"]
    assert body["temperature"] == 0.0 and body["max_tokens"] == 300
    assert "structured_outputs" not in body and "guided_json" not in body


@pytest.mark.parametrize("provider", ["openai", "azure", "gemini-openai", "vllm", "ollama"])
def test_encoded_body_equals_chat_body(provider: str) -> None:
    req = VLMRequest(
        role=Role.LOCALIZER,
        images=(ImagePart(tiny_png(40, 30, 1)), ImagePart(tiny_png(8, 8, 2), detail="low")),
        system_text='quotes " and \\ and unicode é',
        user_texts=("Target transition: contact", "Rejected tile: 3"),
        prompt_id="localizer",
        prompt_version="1",
    )
    profile = get_profile(provider)
    assert json.loads(req.encode_body(profile, "m")) == req.chat_body(profile, "m")
    extra = ({"role": "assistant", "content": "x"},)
    assert json.loads(req.encode_body(profile, "m", extra))["messages"][-1] == extra[0]


def test_batch_line_uses_cache_key_and_openai_shape() -> None:
    req = request()
    line = req.to_batch_line("gpt-4o")
    assert line["custom_id"] == req.cache_key("gpt-4o")
    assert line["method"] == "POST" and line["url"] == "/v1/chat/completions"
    assert line["body"] == req.chat_body(get_profile("openai"), "gpt-4o")
    json.dumps(line)  # one line of a .jsonl batch file


def test_azure_url_and_api_key_header() -> None:
    profile = get_profile("azure", api_version="2024-10-21")
    url = profile.url("https://res.openai.azure.com/", "my-gpt4o")
    assert url == (
        "https://res.openai.azure.com/openai/deployments/my-gpt4o/chat/completions"
        "?api-version=2024-10-21"
    )
    headers = profile.headers("k")
    assert headers["api-key"] == "k" and "Authorization" not in headers
    assert "response_format" in request().chat_body(profile, "my-gpt4o")


def test_gemini_url_and_bearer() -> None:
    profile = get_profile("gemini-openai")
    url = profile.url(
        "https://generativelanguage.googleapis.com/v1beta/openai/", "gemini-2.0-flash"
    )
    assert url == "https://generativelanguage.googleapis.com/v1beta/openai/chat/completions"
    assert profile.headers("k")["Authorization"] == "Bearer k"


def test_gemini_error_list_is_parsed() -> None:
    body = json.dumps(
        [
            {
                "error": {
                    "code": 400,
                    "message": "Invalid JSON payload received.",
                    "status": "INVALID_ARGUMENT",
                }
            }
        ]
    )
    error = parse_error_body(body)
    assert error.message == "Invalid JSON payload received."
    assert error.code == "400" and error.type == "INVALID_ARGUMENT"
    openai_style = parse_error_body('{"error": {"message": "m", "type": "t", "code": "c"}}')
    assert (openai_style.message, openai_style.type, openai_style.code) == ("m", "t", "c")
    assert parse_error_body("<html>Bad gateway</html>").message == "<html>Bad gateway</html>"


async def test_gemini_error_list_end_to_end(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GEMINI_API_KEY", "g-key")
    gemini_429 = json.dumps(
        [
            {
                "error": {
                    "code": 429,
                    "message": "Resource has been exhausted",
                    "status": "RESOURCE_EXHAUSTED",
                }
            }
        ]
    )
    gemini_400 = json.dumps(
        [
            {
                "error": {
                    "code": 400,
                    "message": "Request contains an invalid argument.",
                    "status": "INVALID_ARGUMENT",
                }
            }
        ]
    )
    async with FaultServer() as server:
        server.script(
            Fault("status", status=429, body=gemini_429),
            Fault("status", status=400, body=gemini_400),
        )
        cfg = OrchestratorConfig(
            base_url=server.base_url,
            provider="gemini-openai",
            model="gemini-2.0-flash",
            progress=False,
            clock=FakeClock(),
            seed=0,
        )
        async with Orchestrator(cfg) as orch:
            with pytest.raises(RequestFailed, match="invalid argument") as info:
                await orch.submit(request())
    assert info.value.status == 400 and info.value.attempts == 2
    assert server.received_headers[0]["Authorization"] == "Bearer g-key"


def test_vllm_drops_detail_and_uses_structured_outputs() -> None:
    body = request().chat_body(get_profile("vllm"), "Qwen2.5-VL")
    assert "detail" not in image_url(body)
    assert body["structured_outputs"] == {"json": request().answer_schema.json_schema}
    assert "response_format" not in body and "guided_json" not in body


@pytest.mark.parametrize(
    ("version", "field"),
    [
        ("0.11.2", "guided_json"),
        ("0.12.0", "structured_outputs"),
        ("0.13.1rc1", "structured_outputs"),
    ],
)
def test_vllm_version_switch(version: str, field: str) -> None:
    body = request().chat_body(get_profile("vllm", server_version=version), "m")
    other = {"guided_json", "structured_outputs"} - {field}
    assert field in body and not (other & set(body))
    assert "detail" not in image_url(body)


def test_ollama_format_field() -> None:
    body = request().chat_body(get_profile("ollama"), "llava")
    assert body["format"] == request().answer_schema.json_schema
    assert body["response_format"]["type"] == "json_schema"


async def test_ollama_zero_prompt_tokens_fall_back_to_estimate() -> None:
    async with FaultServer(usage={"prompt_tokens": 0, "completion_tokens": 12}) as server:
        cfg = OrchestratorConfig(
            base_url=server.base_url, provider="ollama", model="llava", progress=False
        )
        async with Orchestrator(cfg) as orch:
            req = request()
            result = await orch.submit(req)
    estimate = req.estimate_tokens()
    assert result.usage["prompt_tokens"] == estimate.prompt > 0
    assert result.usage["completion_tokens"] == 12
    assert result.usage["prompt_tokens_estimated"] is True
    assert orch.accounting.role("checker").prompt_tokens_estimated == 1


async def test_reported_prompt_tokens_are_used_when_present() -> None:
    async with FaultServer(usage={"prompt_tokens": 321, "completion_tokens": 5}) as server:
        cfg = OrchestratorConfig(
            base_url=server.base_url, provider="ollama", model="llava", progress=False
        )
        async with Orchestrator(cfg) as orch:
            result = await orch.submit(request())
    assert result.usage["prompt_tokens"] == 321 and result.usage["prompt_tokens_estimated"] is False


def test_unknown_provider_and_missing_key_name_the_field(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="provider"):
        get_profile("anthropic")
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(ConfigError, match="OPENAI_API_KEY"):
        from egoloc_jax.orchestrator.client import read_api_key

        read_api_key(get_profile("openai"), None)


SECRET = "sk-test-THIS-MUST-NEVER-LEAK-8f3a"


async def test_api_key_never_leaks(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture, tmp_path
) -> None:
    monkeypatch.setenv("EGOLOC_TEST_KEY", SECRET)
    caplog.set_level(logging.DEBUG)
    async with FaultServer() as server:
        server.script("500", "429:retry-after-ms=5", "drop")
        cfg = OrchestratorConfig(
            base_url=server.base_url,
            provider="openai",
            api_key_env="EGOLOC_TEST_KEY",
            cache_path=tmp_path / "c.sqlite",
            progress=True,
            clock=FakeClock(),
            seed=0,
        )
        import io

        stream = io.StringIO()
        async with Orchestrator(cfg, progress_stream=stream) as orch:
            ok = await orch.submit(request())
            server.script("401")
            with pytest.raises(RequestFailed) as failed:
                await orch.submit(request(trial=1))
            texts = [
                repr(orch),
                repr(orch.client),
                repr(orch.config),
                repr(ok),
                str(ok.usage),
                ok.cache_key,
                repr(failed.value),
                str(failed.value),
                repr(failed.value.last),
                json.dumps(request().to_batch_line("gpt-4o")),
                orch.summary(),
                json.dumps(ok.call_record()),
            ]
    # It was really used, as a Bearer token...
    assert server.received_headers[0]["Authorization"] == f"Bearer {SECRET}"
    # ... and appears nowhere else.
    texts += [caplog.text, stream.getvalue()]
    for text in texts:
        assert SECRET not in text
    for path in tmp_path.iterdir():
        assert SECRET.encode() not in path.read_bytes(), path.name
    client = ChatClient(
        server.base_url, "gpt-4o", get_profile("openai"), api_key_env="EGOLOC_TEST_KEY"
    )
    async with client:
        assert (
            SECRET not in repr(client)
            and SECRET not in repr(client._key)
            and SECRET not in f"{client._key}"
        )
