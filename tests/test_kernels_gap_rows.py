"""Uniform anchor rows over stretches without wrist observations (kernels.sampling.gap_rows)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from egoloc_jax.kernels.dynamics import STATUS_GAP_ROWS, clip_dynamics
from egoloc_jax.kernels.sampling import anchor_candidates, gap_row_count, gap_rows
from hypothesis import given, settings
from hypothesis import strategies as st

from egoloc_jax.visual.window import window_frames

T = 40


def _rows(unobserved: np.ndarray, length: int, *, min_gap: int = 8, n_adj: int = 2):
    spacing = n_adj * n_adj
    rows = gap_row_count(len(unobserved), min_gap=min_gap, n_ac=5, spacing=spacing)
    run = jax.jit(partial(gap_rows, min_gap=min_gap, max_rows=rows, n_ac=5, spacing=spacing))
    frames, mask = run(jnp.asarray(unobserved), length)
    return np.asarray(frames), np.asarray(mask)


def _stretches(unobserved: np.ndarray, length: int) -> list[tuple[int, int]]:
    """Maximal runs [a, b] of unobserved frames inside the length (NumPy reference)."""
    out, start = [], None
    for t in range(length):
        if unobserved[t] and start is None:
            start = t
        if start is not None and (t == length - 1 or not unobserved[t + 1]):
            if unobserved[t]:
                out.append((start, t))
                start = None
    return out


def test_a_hand_out_of_view_gets_overlapping_windows() -> None:
    # The wrist unseen on frames 4..22 (a synthetic clip whose hand leaves the view).
    u = np.zeros(30, bool)
    u[4:23] = True
    frames, mask = _rows(u, 30)
    got = [frames[r][mask[r]].tolist() for r in range(len(frames)) if mask[r].any()]
    assert got == [[4, 7, 10, 13, 16], [19, 22]]
    # Windows of 4 frames, 3 apart: they share a frame, from the one before to the one after.
    windows = [window_frames(a, 2, 30).frames for row in got for a in row]
    assert windows[0] == (3, 4, 5, 6) and windows[-1] == (21, 22, 23, 24)


def test_short_stretches_and_none_get_no_rows() -> None:
    u = np.zeros(T, bool)
    u[5:12] = True  # 7 frames, under min_gap = 8
    assert not _rows(u, T)[1].any()
    assert not _rows(np.zeros(T, bool), T)[1].any()
    # Frames past the clip's length are padding, not a stretch.
    u = np.zeros(T, bool)
    u[25:] = True
    assert not _rows(u, 25)[1].any()


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.booleans(), min_size=T, max_size=T),
    st.integers(min_value=2, max_value=T),
    st.sampled_from([2, 3]),
    st.integers(min_value=2, max_value=12),
)
def test_every_transition_of_a_long_stretch_is_inside_one_window(bits, length, n_adj, min_gap):
    u = np.asarray(bits, bool)
    frames, mask = _rows(u, length, min_gap=min_gap, n_adj=n_adj)
    anchors = frames[mask]
    assert np.all((anchors >= 0) & (anchors < length))
    long = [(a, b) for a, b in _stretches(u, length) if b - a + 1 >= min_gap]
    windows = [set(window_frames(int(a), n_adj, length).frames) for a in anchors]
    for a, b in long:
        for t in range(max(a - 1, 0), min(b, length - 2) + 1):
            assert any({t, t + 1} <= w for w in windows), (a, b, t, anchors.tolist())
    if not long:
        assert not mask.any()
    # A row never holds two stretches: its anchors are consecutive steps of one lattice (the
    # last one may be pulled back inside the clip).
    step = n_adj * n_adj - 1
    for r in range(len(frames)):
        row = frames[r][mask[r]]
        assert np.all((np.diff(row) == step) | ((np.diff(row) < step) & (row[1:] == length - 1)))


def test_candidates_append_gap_rows_unless_uniform() -> None:
    u = np.zeros(T, bool)
    u[4:23] = True
    speed = jnp.linspace(0.1, 0.5, T)
    run = jax.jit(partial(anchor_candidates, n_ac=5, spacing=4, min_gap=8))
    with_min = run(jnp.asarray([12.0, 0.0]), jnp.asarray([True, False]), speed, T, unobserved=u)
    assert with_min.frames.shape[0] == 2 + gap_row_count(T, min_gap=8, n_ac=5, spacing=4)
    gap = np.asarray(with_min.row_mask[2:])
    assert gap.sum() == 2
    np.testing.assert_allclose(np.asarray(with_min.weights)[2:][gap].sum(axis=1), 1.0, atol=1e-6)
    no_min = run(jnp.zeros(2), jnp.zeros(2, bool), speed, T, unobserved=u)
    assert bool(no_min.used_uniform) and not np.asarray(no_min.row_mask[2:]).any()


def test_vmap_matches_a_loop() -> None:
    rng = np.random.default_rng(3)
    u = rng.random((4, T)) < 0.6
    lengths = np.array([T, 30, 17, 9], np.int32)
    rows = gap_row_count(T, min_gap=8, n_ac=5, spacing=4)
    run = partial(gap_rows, min_gap=8, max_rows=rows, n_ac=5, spacing=4)
    batched = jax.jit(jax.vmap(run))(jnp.asarray(u), jnp.asarray(lengths))
    for i in range(4):
        frames, mask = run(jnp.asarray(u[i]), int(lengths[i]))
        np.testing.assert_array_equal(np.asarray(batched[1][i]), np.asarray(mask))
        np.testing.assert_array_equal(
            np.asarray(batched[0][i])[np.asarray(mask)], np.asarray(frames)[np.asarray(mask)]
        )


def test_dynamics_cover_a_stretch_the_wrist_was_not_seen() -> None:
    t = np.arange(30, dtype=np.float32)
    wrist = np.stack([0.01 * t, np.zeros(30), np.full(30, 0.5)], axis=1).astype(np.float32)
    wrist[25:] = wrist[24]  # still at the end: one minimum, far from the stretch
    valid = np.ones(30, bool)
    valid[4:23] = False
    run = jax.jit(partial(clip_dynamics, fps=5.0, max_minima=8))
    out = run(jnp.asarray(wrist), jnp.asarray(valid), 30)
    assert int(out.status) & STATUS_GAP_ROWS
    frames = np.asarray(out.candidates)[np.asarray(out.candidate_mask)]
    assert {4, 7, 10, 13, 16, 19, 22} <= set(frames.tolist())
    off = jax.jit(partial(clip_dynamics, fps=5.0, max_minima=8, gap_min_s=None))
    out = off(jnp.asarray(wrist), jnp.asarray(valid), 30)
    assert not int(out.status) & STATUS_GAP_ROWS and out.candidates.shape[0] == 8
