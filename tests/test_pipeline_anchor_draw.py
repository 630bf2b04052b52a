"""The runner's anchor draws: seeded by (seed, trial, clip, minimum, attempt), from the kernel."""

import jax
import numpy as np
from egoloc_jax.kernels.sampling import sample_anchor

from egoloc_jax.pipeline.runner import anchor_drawer


def reference(seed: int, trial: int, clip: str, minimum: int, attempt: int, w, a) -> int:
    import zlib

    key = jax.random.fold_in(jax.random.PRNGKey(seed), trial)
    key = jax.random.fold_in(key, zlib.crc32(clip.encode()))
    key = jax.random.fold_in(jax.random.fold_in(key, minimum), attempt)
    return int(sample_anchor(key, w, a)[0])


def test_draws_follow_the_documented_keys_and_never_an_excluded_candidate() -> None:
    rng = np.random.default_rng(1)
    for i in range(40):
        w = rng.random(5).astype(np.float32)
        a = rng.random(5) < 0.7
        a[rng.integers(0, 5)] = True
        seed, trial, minimum, attempt = (int(x) for x in rng.integers(0, 6, size=4))
        draw = anchor_drawer(seed, trial, f"clip_{i}", 5)
        got = draw(minimum, attempt, w, a.copy())
        assert got == reference(seed, trial, f"clip_{i}", minimum, attempt, w, a)
        assert a[got]


def test_a_short_pool_is_padded_to_n_ac() -> None:
    draw = anchor_drawer(0, 0, "clip", 5)
    w = np.array([0.2, 0.8], np.float32)
    a = np.array([False, True])
    assert draw(0, 0, w, a) == 1
