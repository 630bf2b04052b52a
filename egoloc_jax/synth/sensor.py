"""The sensors: a RealSense D435i-like depth camera and a colour camera.

Depth: noise sigma = DEPTH_NOISE_K * z^2 (stereo error grows with distance squared), no reading (0)
outside [DEPTH_MIN_M, DEPTH_MAX_M], on most pixels of dark, infrared-absorbing surfaces, along
depth edges (the far side of a jump, where the projector's pattern is shadowed) and at rare
random speckles. Colour: Lambertian shading, Gaussian read noise, shot noise and mild vignetting.

Random numbers come from per-clip banks sliced at random offsets each frame: drawing 300,000
normals per frame would cost more than rendering it.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "DEPTH_EDGE_DROP",
    "DEPTH_MAX_M",
    "DEPTH_MIN_M",
    "DEPTH_NOISE_K",
    "NoiseBank",
    "d435i_intrinsics",
    "depth_sigma",
    "sense_depth",
    "sense_rgb",
    "shade",
]

DEPTH_NOISE_K = 0.0025  # m^-1: sigma 0.4 mm at 0.4 m, 2.5 mm at 1 m, 10 mm at 2 m
DEPTH_MIN_M = 0.2
DEPTH_MAX_M = 6.0
DEPTH_EDGE_REL = 0.04  # a jump larger than 4 % of the depth is an edge
DEPTH_EDGE_DROP = 0.85
DEPTH_DARK_DROP = 0.9
DEPTH_SPECKLE = 0.002
RGB_READ_NOISE = 2.0
RGB_SHOT_NOISE = 0.012  # times the level: a linear stand-in for sqrt shot noise
AMBIENT = 0.42
LIGHT_WORLD = np.array([-0.35, -0.45, 1.0]) / np.linalg.norm([-0.35, -0.45, 1.0])
_PAD = 48


def d435i_intrinsics(width: int, height: int):
    """Colour intrinsics of a D435i scaled to `width` x `height` (square pixels, centred).

    Near 4:3 sizes scale the 640x480 mode (fx 615); others the 1280x720 mode (fx 912), whose
    424x240 scaling gives fx 302.
    """
    from egoloc_jax.io.types import Intrinsics

    if abs(width / height - 4 / 3) < 0.05:
        fx = 615.0 * width / 640.0
    else:
        fx = 912.0 * width / 1280.0
    return Intrinsics(fx=fx, fy=fx, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)


def depth_sigma(z: np.ndarray) -> np.ndarray:
    return DEPTH_NOISE_K * z * z


class NoiseBank:
    """Per-clip banks of normal and uniform variates, sliced at random offsets per frame."""

    def __init__(self, rng: np.random.Generator, width: int, height: int) -> None:
        self.rng = rng
        self.w, self.h = width, height
        shape = (height + _PAD, width + _PAD)
        self.normal = rng.standard_normal((*shape, 4), dtype=np.float32)
        self.uniform = rng.random((*shape, 2), dtype=np.float32)
        yy, xx = np.mgrid[0:height, 0:width]
        r2 = ((xx - width / 2) / (width / 2)) ** 2 + ((yy - height / 2) / (height / 2)) ** 2
        self.vignette = (1.0 - 0.12 * r2 / 2).astype(np.float32)

    def _offset(self) -> tuple[int, int]:
        oy, ox = self.rng.integers(0, _PAD, 2)
        return int(oy), int(ox)

    def normals(self, channels: slice) -> np.ndarray:
        oy, ox = self._offset()
        return self.normal[oy : oy + self.h, ox : ox + self.w, channels]

    def uniforms(self, channel: int) -> np.ndarray:
        oy, ox = self._offset()
        return self.uniform[oy : oy + self.h, ox : ox + self.w, channel]


def shade(frame, albedo_luts: list[np.ndarray], vignette: np.ndarray) -> np.ndarray:
    """Shaded colour planes [3, H, W] float32 in 0..255 (albedo per material times shading).

    `albedo_luts` are three 256-entry uint8 tables (one per channel): cv2.LUT maps the material
    buffer through them far faster than NumPy fancy indexing."""
    import cv2

    s = frame.shade * vignette
    out = np.empty((3, *s.shape), np.float32)
    for c in range(3):
        np.multiply(cv2.LUT(frame.material, albedo_luts[c]), s, out=out[c])
    return out


def sense_rgb(planes: np.ndarray, bank: NoiseBank) -> np.ndarray:
    """Sensor noise on shaded planes [3, H, W]; returns uint8 [H, W, 3]."""
    noise = bank.normals(slice(0, 3))
    out = np.empty((bank.h, bank.w, 3), np.uint8)
    for c in range(3):
        img = planes[c]
        # read noise plus a linearised shot noise (sigma grows with the signal)
        sigma = img * RGB_SHOT_NOISE + RGB_READ_NOISE
        sigma *= noise[..., c]
        img += sigma
        np.clip(img, 0.0, 255.0, out=img)
        img += 0.5
        out[..., c] = img
    return out


def sense_depth(z: np.ndarray, dark: np.ndarray, bank: NoiseBank) -> np.ndarray:
    """Noisy depth in metres with 0 for no reading, from the clean camera z of each pixel."""
    out = z + depth_sigma(z) * bank.normals(slice(3, 4))[..., 0]
    drop = (z < DEPTH_MIN_M) | (z > DEPTH_MAX_M)
    u = bank.uniforms(0)
    # Far side of a depth jump, horizontally and vertically.
    jump_x = np.abs(z[:, 1:] - z[:, :-1]) > DEPTH_EDGE_REL * np.minimum(z[:, 1:], z[:, :-1])
    jump_y = np.abs(z[1:, :] - z[:-1, :]) > DEPTH_EDGE_REL * np.minimum(z[1:, :], z[:-1, :])
    edge = np.zeros_like(drop)
    far_right = z[:, 1:] > z[:, :-1]
    edge[:, 1:] |= jump_x & far_right
    edge[:, :-1] |= jump_x & ~far_right
    far_down = z[1:, :] > z[:-1, :]
    edge[1:, :] |= jump_y & far_down
    edge[:-1, :] |= jump_y & ~far_down
    # The projector sits left of the depth imager, so shadows extend one more pixel leftwards.
    edge[:, :-1] |= edge[:, 1:] & (u[:, :-1] < 0.5)
    drop |= edge & (u < DEPTH_EDGE_DROP)
    drop |= dark & (bank.uniforms(1) < DEPTH_DARK_DROP)
    drop |= u > 1.0 - DEPTH_SPECKLE
    out[drop] = 0.0
    return out
