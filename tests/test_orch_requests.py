"""Requests: cache keys, token estimates (GPT-4o's tile rule), image headers and answer schemas."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from egoloc_jax.orchestrator import (
    CHECKER_SCHEMA,
    DISCRIMINATOR_SCHEMA,
    AnswerInvalid,
    DecodingParams,
    ImageFormatError,
    ImagePart,
    Role,
    VLMRequest,
    image_size,
    image_tokens,
    localizer_schema,
    role_schema,
)
from egoloc_jax.orchestrator.testserver import tiny_png
from hypothesis import given, settings
from hypothesis import strategies as st


def jpeg(width: int, height: int) -> bytes:
    return cv2.imencode(".jpg", np.zeros((height, width, 3), np.uint8))[1].tobytes()


def base(**kw) -> VLMRequest:
    fields = dict(
        role=Role.LOCALIZER,
        images=(ImagePart(tiny_png(20, 10)),),
        system_text="sys",
        user_texts=("Target transition: contact", "Layout: 2 x 2 grid"),
        prompt_id="localizer",
        prompt_version="3",
    )
    fields.update(kw)
    return VLMRequest(**fields)


def test_cache_key_covers_what_changes_the_answer() -> None:
    ref = base().cache_key("gpt-4o")
    assert ref == base().cache_key("gpt-4o") and len(ref) == 64
    changed = [
        base().cache_key("gpt-4o-mini"),
        base(images=(ImagePart(tiny_png(20, 10, 1)),)).cache_key("gpt-4o"),
        base(images=(ImagePart(tiny_png(20, 10), detail="low"),)).cache_key("gpt-4o"),
        base(prompt_version="4").cache_key("gpt-4o"),
        base(prompt_id="other").cache_key("gpt-4o"),
        base(decoding=DecodingParams(temperature=0.2)).cache_key("gpt-4o"),
        base(decoding=DecodingParams(seed=1)).cache_key("gpt-4o"),
        base(decoding=DecodingParams(max_tokens=301)).cache_key("gpt-4o"),
        base(schema=localizer_schema(9)).cache_key("gpt-4o"),
        base(trial=1).cache_key("gpt-4o"),
        base(role=Role.CHECKER, schema=localizer_schema()).cache_key("gpt-4o"),
        base(system_text="sys2").cache_key("gpt-4o"),
        base(user_texts=("Target transition: separation", "Layout: 2 x 2 grid")).cache_key(
            "gpt-4o"
        ),
    ]
    assert ref not in changed and len(set(changed)) == len(changed)
    # ... and nothing that does not: priority, clip id, echoed metadata.
    assert base(priority=99, clip_id="x", metadata={"anchor": 5}).cache_key("gpt-4o") == ref


def test_request_is_frozen_and_repr_is_short() -> None:
    req = base(metadata={"anchor": 3, "frames": [1, 2]})
    with pytest.raises(dataclasses.FrozenInstanceError):
        req.trial = 2  # type: ignore[misc]
    with pytest.raises(TypeError):
        req.metadata["anchor"] = 4  # type: ignore[index]
    assert "base64" not in repr(req) and len(repr(req)) < 200
    assert "data=" not in repr(req.images[0])


def test_image_part_checks_its_hash_and_bytes() -> None:
    png = tiny_png(4, 4)
    part = ImagePart(png)
    assert part.mime == "image/png" and len(part.sha256) == 64
    assert ImagePart(png, sha256=part.sha256).sha256 == part.sha256
    with pytest.raises(ValueError, match="sha256"):
        ImagePart(png, sha256="0" * 64)
    with pytest.raises(ValueError, match="detail"):
        ImagePart(png, detail="ultra")
    with pytest.raises(ImageFormatError, match="neither a JPEG nor a PNG"):
        ImagePart(b"GIF89a....")
    assert ImagePart(jpeg(10, 10)).mime == "image/jpeg"


@pytest.mark.parametrize(("w", "h"), [(640, 480), (1, 1), (3000, 17), (1024, 4096), (513, 769)])
def test_image_size_from_headers(w: int, h: int) -> None:
    assert image_size(jpeg(w, h)) == (w, h)
    assert image_size(cv2.imencode(".png", np.zeros((h, w), np.uint8))[1].tobytes()) == (w, h)
    progressive = cv2.imencode(
        ".jpg", np.zeros((h, w, 3), np.uint8), [cv2.IMWRITE_JPEG_PROGRESSIVE, 1]
    )
    assert image_size(progressive[1].tobytes()) == (w, h)


def test_image_size_errors_name_the_field() -> None:
    with pytest.raises(ImageFormatError, match=r"frame\.jpg"):
        image_size(b"\xff\xd8\xff\xd9", field="frame.jpg")


def test_gpt4o_tile_rule_known_values() -> None:
    # OpenAI's worked examples: 1024x1024 high -> 765; 2048x4096 high -> 1105; low -> 85.
    assert image_tokens(1024, 1024, "high") == 765
    assert image_tokens(2048, 4096, "high") == 1105
    assert image_tokens(4096, 8192, "low") == 85
    assert image_tokens(512, 512, "high") == 255
    # Images are only ever shrunk: a 640 x 480 frame stays as it is, two tiles wide.
    assert image_tokens(640, 480, "high") == 425
    assert image_tokens(3000, 1500, "high") == 1105  # -> 2048x1024 -> 1536x768: 3 x 2 tiles
    assert image_tokens(100, 100, "high") == 255


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 10_000), st.integers(1, 10_000))
def test_tile_rule_properties(w: int, h: int) -> None:
    tokens = image_tokens(w, h)
    assert (tokens - 85) % 170 == 0
    assert 255 <= tokens <= 85 + 170 * 4 * 2  # never more than 2048 x 768: 4 x 2 tiles
    assert image_tokens(w, h) == image_tokens(h, w)


def test_estimate_includes_text_images_and_output() -> None:
    req = base(images=(ImagePart(jpeg(1024, 1024)), ImagePart(jpeg(64, 64), detail="low")))
    est = req.estimate_tokens()
    assert est.completion == 300
    assert est.prompt > 765 + 85 and est.prompt < 765 + 85 + 60


def test_schemas_validate_and_name_the_field() -> None:
    assert (
        DISCRIMINATOR_SCHEMA.validate('{"reasoning": "r", "answer": "Neither"}').answer == "neither"
    )
    assert CHECKER_SCHEMA.validate('```json\n{"answer": "yes"}\n```').answer == "yes"
    loc = localizer_schema(4)
    assert loc.validate('{"frame": 4}').frame == 4
    assert loc.validate('{"frame": "2", "reasoning": ""}').frame == 2
    assert loc.validate('{"frame": 3.0}').frame == 3
    cases = [
        (loc, '{"frame": 5}', "frame"),
        (loc, '{"frame": 0}', "frame"),
        (loc, '{"frame": 2.5}', "frame"),
        (loc, '{"frame": true}', "frame"),
        (loc, "{}", "frame"),
        (CHECKER_SCHEMA, '{"answer": "maybe"}', "answer"),
        (CHECKER_SCHEMA, '{"answer": "yes", "reasoning": 3}', "reasoning"),
        (DISCRIMINATOR_SCHEMA, "[1, 2]", "<body>"),
        (DISCRIMINATOR_SCHEMA, "not json", "<body>"),
        (DISCRIMINATOR_SCHEMA, "", "<body>"),
    ]
    for schema, text, field in cases:
        with pytest.raises(AnswerInvalid) as info:
            schema.validate(text)
        assert info.value.field == field, text
    strict = loc.json_schema
    assert strict["additionalProperties"] is False and set(strict["required"]) == {
        "reasoning",
        "frame",
    }
    assert strict["properties"]["frame"]["maximum"] == 4


def test_role_schema_wraps_a_given_json_schema() -> None:
    given = {
        "type": "object",
        "properties": {
            "reasoning": {"type": "string"},
            "frame": {"type": "integer", "minimum": 1, "maximum": 9},
        },
        "required": ["reasoning", "frame"],
        "additionalProperties": False,
    }
    schema = role_schema("localizer", given)
    assert schema.json_schema == given and schema.name == "localizer"
    assert schema.validate('{"reasoning": "", "frame": 9}').frame == 9
    with pytest.raises(AnswerInvalid):
        schema.validate('{"reasoning": "", "frame": 10}')
    assert role_schema(Role.CHECKER) is CHECKER_SCHEMA
    with pytest.raises(ValueError, match="role"):
        role_schema("narrator")
