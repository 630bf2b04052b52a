"""Checker and second-round images, and --save-prompts output."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egoloc_jax.visual import (
    SINGLE_MAX_SIDE,
    checker_images,
    decode_jpeg,
    localizer_images,
    save_prompt_images,
    second_round_images,
    window_frames,
)


def flat_clip(num_frames: int = 30, width: int = 640, height: int = 480) -> np.ndarray:
    t = np.arange(num_frames)
    colours = np.stack([(37 * t) % 200 + 40, (91 * t) % 200 + 40, 255 - (53 * t) % 200], 1)
    return np.broadcast_to(
        colours.astype(np.uint8)[:, None, None, :], (num_frames, height, width, 3)
    ).copy()


def test_checker_shows_the_frame_alone():
    rgb = flat_clip()
    prompt = checker_images(rgb, 13, anchor=12)
    assert (prompt.role, prompt.round, prompt.frames, prompt.anchor) == ("checker", 1, (13,), 12)
    (image,) = prompt.images
    assert (image.width, image.height) == (640, 480)
    back = decode_jpeg(image.data)
    assert np.abs(back.reshape(-1, 3).mean(0) - rgb[13, 0, 0]).max() < 2  # no badge, no border
    big = checker_images(np.zeros((3, 1080, 1920, 3), np.uint8), 0)
    assert max(big.images[0].width, big.images[0].height) == SINGLE_MAX_SIDE
    with pytest.raises(ValueError, match="rgb"):
        checker_images(rgb, 30)


def test_second_round_is_the_grid_then_the_rejected_frame():
    rgb = flat_clip()
    window = window_frames(12, 2, len(rgb))
    first = localizer_images(rgb, window)
    second = second_round_images(rgb, window, 3, grid=first)
    assert (second.role, second.round) == ("localizer", 2)
    assert len(second.images) == 2 and second.images[0] == first.images[0]
    assert second_round_images(rgb, window, 3).images[0].data == first.images[0].data
    assert second.meta["rejected_tile"] == 3 and second.meta["rejected_frame"] == window.frames[2]
    negative = decode_jpeg(second.images[1].data)
    h, w = negative.shape[:2]
    # The rejected frame, with its tile badge at the top-left corner only.
    assert (
        np.abs(
            negative[h // 2 :, w // 2 :].reshape(-1, 3).mean(0) - rgb[window.frames[2], 0, 0]
        ).max()
        < 2
    )
    assert (negative[:60, :60].min(axis=2) < 30).any()
    assert second.tokens == first.tokens + second.images[1].tokens
    with pytest.raises(ValueError, match="frame"):
        second_round_images(rgb, window, 5)
    with pytest.raises(ValueError, match="grid"):
        second_round_images(rgb, window_frames(20, 2, len(rgb)), 1, grid=first)


def test_save_prompt_images_writes_exactly_what_was_sent(tmp_path):
    rgb = flat_clip()
    window = window_frames(12, 3, len(rgb))
    prompt = second_round_images(rgb, window, 4)
    paths = save_prompt_images(
        tmp_path / "prompts",
        prompt,
        name="clip_a/t0/c3",
        prompt_id="localizer_second_round.v1",
        system="sys",
        user="usr",
    )
    assert [p.name for p in paths] == [
        "clip_a_t0_c3.1.jpg",
        "clip_a_t0_c3.2.jpg",
        "clip_a_t0_c3.json",
    ]
    for path, image in zip(paths[:2], prompt.images, strict=True):
        assert path.read_bytes() == image.data
    sidecar = json.loads(paths[2].read_text())
    assert sidecar["role"] == "localizer" and sidecar["round"] == 2
    assert sidecar["anchor"] == 12 and sidecar["frames"] == list(window.frames)
    assert sidecar["tiles"] == {str(k): f for k, f in window.tile_map().items()}
    assert sidecar["meta"]["anchor_tile"] == 5 and sidecar["meta"]["rejected_tile"] == 4
    assert [i["sha256"] for i in sidecar["images"]] == list(prompt.image_hashes)
    assert [i["file"] for i in sidecar["images"]] == ["clip_a_t0_c3.1.jpg", "clip_a_t0_c3.2.jpg"]
    assert (sidecar["prompt_id"], sidecar["system"], sidecar["user"]) == (
        "localizer_second_round.v1",
        "sys",
        "usr",
    )
    # The default name is deterministic and distinct per prompt.
    a = save_prompt_images(tmp_path, localizer_images(rgb, window))
    b = save_prompt_images(tmp_path, localizer_images(rgb, window))
    c = save_prompt_images(tmp_path, checker_images(rgb, 3))
    assert a == b and a[0] != c[0]
