import jax
import numpy as np
from egoloc_jax.kernels.hand_mask import batched_hand_exclusion, hand_exclusion_mask
from hypothesis import given, settings
from hypothesis import strategies as st


def reference_mask(depth, box, valid, hand_depth, margin=0.25, band=0.15):
    """The same rule in plain NumPy loops."""
    height, width = depth.shape
    out = np.zeros_like(depth, dtype=bool)
    if not valid:
        return out
    x0, y0, x1, y1 = box
    px, py = margin * (x1 - x0), margin * (y1 - y0)
    for r in range(height):
        for c in range(width):
            cols_ok = x0 - px <= c <= x1 + px
            in_box = cols_ok and y0 - py <= r <= y1 + py
            corridor = cols_ok and r >= y0 and 0 < depth[r, c] <= hand_depth + band
            out[r, c] = in_box or (corridor and hand_depth > 0)
    return out


def scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    depth = np.full((24, 32), 1.5, np.float32)  # the desk far behind
    depth[8:24, 10:18] = 0.45  # hand, wrist and forearm reaching up from the bottom
    depth[rng.random(depth.shape) < 0.05] = 0.0  # holes
    return depth, np.array([9.0, 7.0, 19.0, 14.0], np.float32)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 2.0), st.integers(0, 5), st.booleans())
def test_matches_numpy_reference(hand_depth: float, seed: int, valid: bool) -> None:
    depth, box = scene(seed)
    got = np.asarray(jax.jit(hand_exclusion_mask)(depth, box, valid, np.float32(hand_depth)))
    np.testing.assert_array_equal(got, reference_mask(depth, box, valid, np.float32(hand_depth)))


def test_forearm_is_excluded_but_background_below_is_not() -> None:
    depth, box = scene()
    mask = np.asarray(hand_exclusion_mask(depth, box, True, 0.45))
    assert mask[22, 12] or depth[22, 12] == 0  # forearm pixel below the box
    assert not mask[22, 2]  # desk pixel outside the corridor columns
    assert not mask[2, 25]


def test_unknown_hand_depth_excludes_the_box_only() -> None:
    depth, box = scene()
    mask = np.asarray(hand_exclusion_mask(depth, box, True, 0.0))
    assert mask[10, 12] and not mask[22, 12]


def test_no_box_excludes_nothing() -> None:
    depth, box = scene()
    assert not np.asarray(hand_exclusion_mask(depth, box, False, 0.45)).any()


def test_vmap_matches_loop() -> None:
    frames = [scene(s) for s in range(3)]
    depth = np.stack([f[0] for f in frames])
    boxes = np.stack([f[1] + i for i, f in enumerate(frames)])
    valid = np.array([True, False, True])
    z = np.array([0.45, 0.45, 0.0], np.float32)
    batched = np.asarray(jax.jit(batched_hand_exclusion)(depth, boxes, valid, z))
    for t in range(3):
        np.testing.assert_array_equal(
            batched[t], hand_exclusion_mask(depth[t], boxes[t], valid[t], z[t])
        )
