"""The three roles on crafted pictures, the seeded error model, and GPT-4o-like usage."""

from __future__ import annotations

import pytest

from egoloc_jax.simvlm import ErrorModel, judge_request, localize, parse_request
from egoloc_jax.simvlm.perception import ContactState
from egoloc_jax.simvlm.request import RequestError, content_hash
from egoloc_jax.simvlm.scenes import (
    chat_body,
    compose_grid,
    compose_pair,
    draw_hand_scene,
    encode_data_url,
)
from egoloc_jax.simvlm.usage import image_tokens, prompt_tokens

PERFECT = ErrorModel(scale=0.0)
APART = draw_hand_scene(12, seed=1)
TOUCH = draw_hand_scene(0, seed=2)


def answer(body: dict, errors: ErrorModel = PERFECT) -> dict:
    return judge_request(parse_request(body), content_hash(body), errors).answer


def url(rgb) -> str:
    return encode_data_url(rgb)


@pytest.mark.parametrize(
    ("left", "right", "expected"),
    [(APART, TOUCH, "contact"), (TOUCH, APART, "separation"), (APART, APART, "neither"),
     (TOUCH, TOUCH, "neither")],
)  # fmt: skip
def test_discriminator_compares_the_two_crops(left, right, expected) -> None:
    out = answer(chat_body("discriminator", [url(compose_pair(left, right))]))
    assert out["answer"] == expected
    assert isinstance(out["reasoning"], str) and out["reasoning"]


def grid_of(gaps: list[int], rows: int, cols: int) -> str:
    return url(compose_grid([draw_hand_scene(g, seed=i) for i, g in enumerate(gaps)], rows, cols))


@pytest.mark.parametrize(
    ("gaps", "grid", "target", "expected"),
    [
        ([20, 8, 0, 0], (2, 2), "contact", 3),
        ([0, 0, 0, 10], (2, 2), "separation", 4),
        ([25, 15, 8, 4, 0, 0, 0, 0, 0], (3, 3), "contact", 5),
        ([0, 0, 6, 12, 20, 30, 30, 30, 30], (3, 3), "separation", 3),
    ],
)
def test_localizer_answers_the_first_tile_of_the_new_state(gaps, grid, target, expected) -> None:
    out = answer(chat_body("localizer", [grid_of(gaps, *grid)], target=target, grid=grid))
    assert out["frame"] == expected


def test_localizer_second_round_never_answers_the_rejected_tile() -> None:
    grid = grid_of([20, 8, 0, 0], 2, 2)
    body = chat_body("localizer", [grid, url(TOUCH)], target="contact", rejected_tile=3)
    assert answer(body)["frame"] == 4  # the next tile in contact
    noisy = ErrorModel(seed=5, scale=4.0)
    for k in range(20):
        b = chat_body("localizer", [grid], target="contact", rejected_tile=3, note=f"#{k}")
        assert answer(b, noisy)["frame"] != 3


def test_localizer_without_a_visible_change_picks_the_most_ambiguous_tile() -> None:
    def state(score: float) -> ContactState:
        return ContactState(score >= 0.5, score, True, True, 5.0, 0, 0.0, "red")

    # Never touching: the nearest approach is the best guess of a contact.
    assert localize([state(s) for s in (0.1, 0.2, 0.45, 0.3)], "contact") == 3
    # Nothing to go on at all: the middle.
    assert localize([state(0.0)] * 9, "contact") == 5
    assert localize([state(0.0)] * 9, "contact", rejected=5) in (4, 6)


@pytest.mark.parametrize(
    ("target", "picture", "expected"),
    [("contact", TOUCH, "yes"), ("contact", APART, "no"), ("separation", APART, "yes"),
     ("separation", TOUCH, "no")],
)  # fmt: skip
def test_checker_says_whether_the_frame_shows_the_target(target, picture, expected) -> None:
    assert answer(chat_body("checker", [url(picture)], target=target))["answer"] == expected


def test_answers_are_deterministic_per_seed_and_content() -> None:
    body = chat_body("localizer", [grid_of([20, 8, 0, 0], 2, 2)], target="contact")
    noisy = ErrorModel(seed=3, scale=5.0)
    first = [answer({**body, "user": str(k)}, noisy)["frame"] for k in range(12)]
    again = [answer({**body, "user": str(k)}, noisy)["frame"] for k in reversed(range(12))]
    assert first == again[::-1]
    other = [
        answer({**body, "user": str(k)}, ErrorModel(seed=4, scale=5.0))["frame"] for k in range(12)
    ]
    assert first != other


def test_error_rates_follow_the_defaults_and_grow_with_tiles() -> None:
    model = ErrorModel()
    assert model.rate("discriminator") == pytest.approx(0.10)
    assert model.rate("checker") == pytest.approx(0.10)
    rates = [model.rate("localizer", tiles=n) for n in (4, 9, 16, 64)]
    assert rates == pytest.approx([0.15, 0.3375, 0.60, 0.75])
    assert ErrorModel(scale=0.0).rate("localizer", tiles=16) == 0.0

    # Empirically: the share of wrong tiles over many contents grows with the grid, and every wrong
    # tile is a plausible one, one or two tiles from the right answer.
    share = {}
    for tiles in (4, 9, 16):
        wrong = 0
        for k in range(2000):
            correct = 1 + k % tiles
            got, erred = model.localizer_answer(correct, tiles, f"key-{k}")
            assert erred == (got != correct)
            assert abs(got - correct) <= 2 and 1 <= got <= tiles
            wrong += erred
        share[tiles] = wrong / 2000
    assert share[4] == pytest.approx(0.15, abs=0.03)
    assert share[4] < share[9] < share[16]
    assert share[16] == pytest.approx(0.60, abs=0.04)


def test_wrong_answers_are_plausible_and_scale_zero_is_perfect() -> None:
    model = ErrorModel(seed=1, scale=3.0)
    flips = {model.discriminator_answer("contact", f"k{i}")[0] for i in range(300)}
    assert flips == {"contact", "separation", "neither"}
    assert {model.checker_answer("yes", f"k{i}")[0] for i in range(300)} == {"yes", "no"}
    perfect = ErrorModel(seed=1, scale=0.0)
    for i in range(300):
        assert perfect.discriminator_answer("neither", f"k{i}") == ("neither", False)
        assert perfect.localizer_answer(2, 16, f"k{i}") == (2, False)


def test_image_tokens_follow_gpt4o_tile_rule() -> None:
    assert image_tokens(1024, 1024) == 765  # OpenAI's worked example
    assert image_tokens(2048, 4096) == 1105  # fit 2048 -> 1024 x 2048 -> 768 x 1536: 6 tiles
    assert image_tokens(4096, 8192, "high") == 1105
    assert image_tokens(512, 512) == 255  # never scaled up
    assert image_tokens(100, 60) == 255
    assert image_tokens(1536, 1152) == 765
    assert image_tokens(4000, 3000, "low") == 85
    # Text: ceil(chars / 4) a part, 3 per message, 3 for the reply.
    assert prompt_tokens(["abcd", "abcde"], [(1024, 1024, "high")], 2) == 1 + 2 + 765 + 6 + 3


def test_requests_that_break_the_contract_name_the_field() -> None:
    good = chat_body("checker", [url(TOUCH)], target="contact")
    with pytest.raises(RequestError, match="messages"):
        parse_request({"model": "m"})
    no_target = {**good, "messages": [good["messages"][0], {"role": "user", "content": "hi"}]}
    with pytest.raises(RequestError, match="Target transition"):
        parse_request(no_target)
    grid = chat_body("localizer", [url(TOUCH)], grid=(2, 2), rejected_tile=7)
    with pytest.raises(RequestError, match="rejected tile 7"):
        parse_request(grid)
    # The role also comes from the layout line when no schema names it (e.g. vLLM's fields).
    bare = {k: v for k, v in good.items() if k != "response_format"}
    bare["messages"] = [{"role": "system", "content": "Be careful."}, good["messages"][1]]
    assert parse_request(bare).role == "checker"


def _holding(touched: tuple[str, ...], seen: tuple[str, ...]) -> ContactState:
    return ContactState(
        True, 0.9, True, True, 0.0, 40, 180.0, touched[0], objects_seen=seen,
        objects_touched=touched,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("before", "after", "expected"),
    [
        # Let go of the red object, which stays in view, and now over a blue one not seen before.
        ((("red",), ("red",)), (("blue",), ("blue", "red")), "separation"),
        # Over a red object, then closed on a blue one that sat untouched in view before.
        ((("red",), ("blue", "red")), (("blue",), ("blue",)), "contact"),
        # Both readings fit: no call.
        ((("red",), ("blue", "red")), (("blue",), ("blue", "red")), "neither"),
        # The same object held throughout.
        ((("red",), ("blue", "red")), (("red",), ("blue", "red")), "neither"),
    ],
)
def test_discriminator_tells_objects_apart_when_the_hand_touches_in_both(
    before, after, expected
) -> None:
    from egoloc_jax.simvlm.judge import state_change

    assert state_change(_holding(*before), _holding(*after)) == expected


def test_discriminator_sees_a_hand_move_from_one_object_to_another() -> None:
    import cv2

    from egoloc_jax.synth import palette

    on_blue = draw_hand_scene(0, object_index=1, seed=3).copy()
    red = tuple(int(c) for c in palette.OBJECT_COLOURS[0])
    cv2.rectangle(on_blue, (255, 185), (300, 225), red, -1)  # the red box, let go, in view
    out = answer(chat_body("discriminator", [url(compose_pair(TOUCH, on_blue))]))
    assert out["answer"] == "separation"
    assert "red" in out["reasoning"] and "blue" in out["reasoning"]
