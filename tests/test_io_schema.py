"""Properties of the JSON schema checkers: what the writer emits, the checkers accept unchanged."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egoloc_jax.io import Annotations, ClipFormatError, ClipMeta, HandFrame, Intrinsics
from egoloc_jax.io.validate import check_annotations, check_hands, check_meta, load_json_strict

W, H = 64, 48
coord_u = st.floats(-W, 2 * W, allow_nan=False)
coord_v = st.floats(-H, 2 * H, allow_nan=False)
point = st.one_of(st.none(), st.tuples(coord_u, coord_v))


@st.composite
def hand_frames(draw: st.DrawFn) -> tuple[HandFrame, ...]:
    n = draw(st.integers(1, 6))
    frames = []
    for t in range(n):
        box = None
        if draw(st.booleans()):
            x0, x1 = sorted(draw(st.tuples(coord_u, coord_u)))
            y0, y1 = sorted(draw(st.tuples(coord_v, coord_v)))
            box = (x0, y0, x1, y1)
        frames.append(
            HandFrame(
                t=t,
                wrist=draw(point),
                bbox=box,
                thumb_tip=draw(point),
                index_tip=draw(point),
                score=draw(st.floats(0, 1)),
            )
        )
    return tuple(frames)


@settings(max_examples=60, deadline=None)
@given(hand_frames())
def test_hands_round_trip(frames: tuple[HandFrame, ...]) -> None:
    payload = json.loads(
        json.dumps({"format": "egoloc-hands/1", "frames": [f.to_json() for f in frames]})
    )
    parsed, problems = check_hands(payload, "h.json", num_frames=len(frames), width=W, height=H)
    assert problems == [] and parsed == frames


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 500).flatmap(lambda n: st.tuples(st.just(n), st.sets(st.integers(0, n - 1)))))
def test_sorted_distinct_annotations_pass_and_any_swap_fails(case: tuple[int, set[int]]) -> None:
    n, frames = case
    values = sorted(frames)
    ann, problems = check_annotations({"contact": values, "separation": []}, "a.json", num_frames=n)
    assert problems == [] and ann == Annotations(tuple(values), ())
    if len(values) >= 2:
        swapped = [values[1], values[0], *values[2:]]
        _, problems = check_annotations(
            {"contact": swapped, "separation": []}, "a.json", num_frames=n
        )
        assert [p.field for p in problems] == ["contact[1]"]


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.1, 240),
    st.integers(1, 4000),
    st.integers(1, 4000),
    st.integers(1, 10**5),
    st.one_of(st.none(), st.floats(1e-5, 1.0)),
)
def test_meta_round_trip(fps: float, w: int, h: int, n: int, unit: float | None) -> None:
    meta = ClipMeta(fps, w, h, n, Intrinsics(500.0, 501.0, w / 2, h / 2), depth_unit_m=unit)
    parsed, problems = check_meta(json.loads(json.dumps(meta.to_json())), "m.json")
    assert problems == [] and parsed == meta


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e400", "-1e400"])
def test_strict_json_rejects_non_finite_numbers(tmp_path: Path, token: str) -> None:
    path = tmp_path / "x.json"
    path.write_text(f'{{"fps": {token}}}')
    assert not math.isfinite(json.loads(path.read_text())["fps"])  # plain json takes it
    with pytest.raises(ClipFormatError) as exc:
        load_json_strict(path, "clip/x.json")
    assert exc.value.file == "clip/x.json" and exc.value.field == "json"
