"""The images and texts, read the way a VLM reads them: by the simulated VLM, from pixels and text only.

With its errors off, the simulated VLM must find the contact and the separation of a drawn scene
through our discriminator crops, grids and checker frames, for several grid sizes. This checks that
the layouts, the `Layout:` lines and the JPEG policy agree with docs/vlm_contract.md end to end.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from egoloc_jax.orchestrator.schemas import CHECKER_SCHEMA, DISCRIMINATOR_SCHEMA, localizer_schema

from egoloc_jax.io.types import HandFrame
from egoloc_jax.prompts import load_prompt
from egoloc_jax.simvlm import ErrorModel, judge_request, parse_request
from egoloc_jax.simvlm import image_tokens as sim_image_tokens
from egoloc_jax.synth.palette import DESK, OBJECT_COLOURS, SKIN, WALL
from egoloc_jax.visual import (
    checker_images,
    discriminator_images,
    image_tokens,
    localizer_images,
    second_round_images,
    window_frames,
)

CONTACT, SEPARATION, NUM_FRAMES = 20, 31, 44


def scene() -> tuple[np.ndarray, list[HandFrame]]:
    """A hand reaches a blue block, closes its fingers on it for frames 20..30, then withdraws."""
    rgb = np.empty((NUM_FRAMES, 480, 640, 3), np.uint8)
    hands = []
    for t in range(NUM_FRAMES):
        f = rgb[t]
        f[:] = WALL
        f[240:] = DESK
        cv2.rectangle(f, (380, 250), (440, 330), OBJECT_COLOURS[1], -1)
        x = 150 + 9 * min(t, 20) if t < SEPARATION else 330 - 9 * (t - 30)
        cv2.ellipse(f, (x, 300), (50, 30), 0, 0, 360, SKIN, -1)
        cv2.rectangle(f, (x - 140, 290), (x - 40, 310), SKIN, -1)
        held = CONTACT <= t < SEPARATION
        if held:
            cv2.rectangle(f, (x, 240), (x + 70, 256), SKIN, -1)
            cv2.rectangle(f, (x, 324), (x + 70, 340), SKIN, -1)
            cv2.rectangle(f, (x + 40, 240), (x + 56, 340), SKIN, -1)
        box = (x - 60, 240, x + 70, 340) if held else (x - 60, 265, x + 52, 332)
        hands.append(HandFrame(t=t, wrist=(x - 40, 300), bbox=box, score=1.0))
    return rgb, hands


def ask(role: str, prompt, **fields):
    p = load_prompt(role)
    system, user = p.render(**fields)
    content = [{"type": "text", "text": user}] + [
        {"type": "image_url", "image_url": {"url": im.data_url(), "detail": im.detail}}
        for im in prompt.images
    ]
    name = "localizer" if role.startswith("localizer") else role
    schema = {
        "discriminator": DISCRIMINATOR_SCHEMA,
        "checker": CHECKER_SCHEMA,
    }.get(name) or localizer_schema(fields.get("n_tiles"))
    body = {
        "model": "sim",
        "messages": [{"role": "system", "content": system}, {"role": "user", "content": content}],
        "response_format": {
            "type": "json_schema",
            "json_schema": {
                "name": name,
                "strict": True,
                "schema": dict(schema.json_schema),
            },
        },
    }
    perfect = ErrorModel(discriminator=0.0, localizer=0.0, checker=0.0)
    return judge_request(parse_request(body), "key", perfect).answer


@pytest.fixture(scope="module")
def clip():
    return scene()


@pytest.mark.parametrize("n_adj", [2, 3, 4])
@pytest.mark.parametrize(("anchor", "event"), [(19, "contact"), (31, "separation"), (8, "neither")])
def test_simulated_vlm_reads_our_prompts(clip, n_adj, anchor, event):
    rgb, hands = clip
    window = window_frames(anchor, n_adj, NUM_FRAMES)
    assert ask("discriminator", discriminator_images(rgb, window, hands))["answer"] == event
    if event == "neither":
        return
    grid = localizer_images(rgb, window)
    fields = {"transition": event, "rows": n_adj, "cols": n_adj, "n_tiles": window.n_tiles}
    tile = ask("localizer", grid, **fields)["frame"]
    truth = CONTACT if event == "contact" else SEPARATION
    assert window.tile_frame(tile) == truth
    verdict = ask("checker", checker_images(rgb, truth), transition=event)["answer"]
    assert verdict == "yes"
    wrong = truth - 3 if event == "contact" else truth - 2  # a frame before the event
    assert ask("checker", checker_images(rgb, wrong), transition=event)["answer"] == "no"
    # Second round: the text's rejected tile and the attached frame are read; the answer moves.
    second = second_round_images(rgb, window, tile, grid=grid)
    again = ask("localizer_second_round", second, **fields, rejected_tile=tile)["frame"]
    assert again != tile


@pytest.mark.parametrize("size", [(640, 480), (1285, 965), (1533, 1153), (1019, 334), (300, 200)])
def test_token_cost_agrees_with_the_simulated_vlm(size):
    assert image_tokens(*size) == sim_image_tokens(*size)
