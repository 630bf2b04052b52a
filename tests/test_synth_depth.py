"""Depth matches the scene's geometry within the D435i-like noise model."""

import numpy as np
import pytest

from egoloc_jax.synth import clip_rng, generate_clip
from egoloc_jax.synth.clip import SynthScene
from egoloc_jax.synth.plan import make_plan
from egoloc_jax.synth.sensor import DEPTH_MAX_M, DEPTH_MIN_M, depth_sigma

SIZE = (212, 120)


@pytest.fixture(scope="module")
def clip_and_clean():
    clip, gt = generate_clip("desktil", 1, 3, size=SIZE)
    # Rebuild the same plan and render noiseless camera z for a few frames.
    plan = make_plan("desktil", clip_rng(3, "desktil", 1), clutter="mid")
    scene = SynthScene(plan, SIZE)
    frames = [0, 10, 20]
    clean = {t: scene.render(t)[0] for t in frames}
    return clip, gt, clean


def test_noisy_depth_is_clean_depth_plus_sigma_z_squared(clip_and_clean):
    clip, _, clean = clip_and_clean
    res, sig = [], []
    for t, frame in clean.items():
        z = frame.z
        d = clip.depth[t]
        valid = d > 0
        assert valid.mean() > 0.6  # holes are the exception, not the rule
        assert ((z[valid] >= DEPTH_MIN_M) & (z[valid] <= DEPTH_MAX_M)).all()
        res.append(d[valid] - z[valid])
        sig.append(depth_sigma(z[valid]))
    res, sig = np.concatenate(res), np.concatenate(sig)
    # Quantised on writing only; in memory the error is Gaussian with sigma = k z^2.
    normed = res / sig
    assert abs(normed.mean()) < 0.05
    assert 0.9 < normed.std() < 1.1
    assert (np.abs(normed) < 6).mean() > 0.9999


def test_holes_sit_on_edges_and_dark_surfaces(clip_and_clean):
    clip, _, clean = clip_and_clean
    frame = clean[10]
    z = frame.z
    d = clip.depth[10]
    holes = d == 0
    jump = np.zeros_like(holes)
    jx = np.abs(np.diff(z, axis=1)) > 0.04 * np.minimum(z[:, 1:], z[:, :-1])
    jump[:, 1:] |= jx
    jump[:, :-1] |= jx
    jump[:, :-2] |= jx[:, 1:]
    jy = np.abs(np.diff(z, axis=0)) > 0.04 * np.minimum(z[1:], z[:-1])
    jump[1:] |= jy
    jump[:-1] |= jy
    from egoloc_jax.synth.scene import MATERIAL_DARK

    dark = frame.material == MATERIAL_DARK
    explained = jump | dark
    # Nearly every hole is an edge or a dark pixel; the rest are rare speckles.
    assert (holes & ~explained).mean() < 0.01
    assert holes[dark].mean() > 0.7
    assert holes[jump].mean() > 0.5


def test_written_depth_is_millimetres(tmp_path, clip_and_clean):
    import cv2

    from egoloc_jax.synth import write_synthetic_clip

    clip, gt, _ = clip_and_clean
    folder = write_synthetic_clip(clip, gt, tmp_path / clip.name)
    png = cv2.imread(str(folder / "depth" / "000010.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint16 and png.shape == (SIZE[1], SIZE[0])
    expect = np.rint(clip.depth[10] / 0.001).astype(np.uint16)
    np.testing.assert_array_equal(png, expect)
