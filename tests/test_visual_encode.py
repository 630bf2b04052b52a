"""JPEG encoding: byte-for-byte determinism, the size policy, and GPT-4o's token tile rule."""

from __future__ import annotations

import base64
import hashlib

import numpy as np
import pytest

from egoloc_jax.visual import (
    billed_size,
    checker_images,
    decode_jpeg,
    discriminator_images,
    encode_jpeg,
    image_tokens,
    localizer_images,
    second_round_images,
    window_frames,
)


@pytest.mark.parametrize(
    ("width", "height", "detail", "tokens"),
    [
        (1024, 1024, "high", 765),
        (2048, 4096, "high", 1105),
        (4096, 8192, "high", 1105),
        (512, 512, "high", 255),
        (640, 480, "high", 425),
        (1536, 1152, "high", 765),
        (1024, 1024, "low", 85),
        (4096, 8192, "low", 85),
    ],
)
def test_token_cost_by_the_tile_rule(width, height, detail, tokens):
    assert image_tokens(width, height, detail) == tokens


def test_billed_size_steps():
    assert billed_size(2048, 4096) == (768, 1536)
    assert billed_size(1024, 1024) == (768, 768)
    assert billed_size(300, 200) == (300, 200)  # never enlarged
    with pytest.raises(ValueError, match="detail"):
        image_tokens(10, 10, "auto")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="image size"):
        image_tokens(0, 10)


def random_clip(seed: int = 0, num_frames: int = 12) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (num_frames, 60, 80, 3), dtype=np.uint8)
    # Smooth-ish content, enlarged, like a real frame; noise alone would be a poor JPEG test.
    return np.repeat(np.repeat(base, 6, axis=1), 6, axis=2)


def test_same_input_same_bytes():
    rgb = random_clip()
    copy = rgb.copy()
    window = window_frames(5, 2, len(rgb))
    for build in (
        lambda x: discriminator_images(x, window, None),
        lambda x: localizer_images(x, window),
        lambda x: checker_images(x, 6),
        lambda x: second_round_images(x, window, 3),
    ):
        a, b = build(rgb), build(copy)
        assert [i.data for i in a.images] == [i.data for i in b.images]
        assert a.image_hashes == b.image_hashes
        assert all(hashlib.sha256(i.data).hexdigest() == i.sha256 for i in a.images)
    other = random_clip(seed=1)
    assert (
        localizer_images(other, window).image_hashes != localizer_images(rgb, window).image_hashes
    )


def test_encoded_image_fields_and_data_url():
    img = np.zeros((480, 640, 3), np.uint8)
    img[100:200, 100:300] = (200, 36, 40)
    enc = encode_jpeg(img)
    assert (enc.width, enc.height, enc.tokens, enc.detail) == (640, 480, 425, "high")
    assert enc.data[:2] == b"\xff\xd8"
    url = enc.data_url()
    assert url.startswith("data:image/jpeg;base64,")
    assert base64.b64decode(url.split(",", 1)[1]) == enc.data
    back = decode_jpeg(enc.data)
    assert np.abs(back[150, 200].astype(int) - (200, 36, 40)).max() < 6  # RGB order kept
    low = encode_jpeg(img, detail="low")
    assert low.tokens == 85 and low.data == enc.data


def test_max_side_shrinks_and_keeps_aspect():
    enc = encode_jpeg(np.zeros((1000, 3000, 3), np.uint8), max_side=1500)
    assert (enc.width, enc.height) == (1500, 500)
    enc = encode_jpeg(np.zeros((100, 200, 3), np.uint8), max_side=1500)
    assert (enc.width, enc.height) == (200, 100)


def test_encode_rejects_bad_arrays():
    with pytest.raises(ValueError, match="image"):
        encode_jpeg(np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="image"):
        encode_jpeg(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(ValueError, match="quality"):
        encode_jpeg(np.zeros((10, 10, 3), np.uint8), quality=0)
    with pytest.raises(ValueError, match="image"):
        decode_jpeg(b"not an image")


@pytest.mark.parametrize("size", [(381, 286), (254, 190), (1024, 768), (100, 75)])
def test_shrinking_matches_area_averaging(size):
    import cv2

    from egoloc_jax.visual._image import resize_to

    rng = np.random.default_rng(3)
    # Detail down to a few output pixels, like a photo at the scale it is shown.
    base = rng.integers(0, 256, (size[1] // 3, size[0] // 3, 3), dtype=np.uint8)
    frame = cv2.resize(base, (1440, 1080), interpolation=cv2.INTER_CUBIC)
    ours = resize_to(frame, *size).astype(int)
    reference = cv2.resize(frame, size, interpolation=cv2.INTER_AREA).astype(int)
    nearest = cv2.resize(frame, size, interpolation=cv2.INTER_NEAREST).astype(int)
    assert ours.shape == reference.shape
    # Within 2 grey levels of area averaging on average (content std is about 60), and far from
    # the aliasing of point sampling.
    assert np.abs(ours - reference).mean() < 2.0
    assert np.abs(ours - reference).mean() < 0.5 * np.abs(nearest - reference).mean()
