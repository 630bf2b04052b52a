"""What the simulated VLM sees in one picture: is the hand touching an object?

It reads pixels only. Skin is the one warm, low-saturation colour of the synthetic world and objects
are saturated (egoloc_jax.synth.palette), so two colour classifiers, tolerant of shading, JPEG and
noise, find the hand and the objects. A hand is judged in contact when its skin borders an object
region (after a small dilation) along enough of the object's outline and from enough directions that
the fingers look closed on it, or along a long stretch of the outline from any side. Depth is never used: a hand passing in front of an object looks like
contact, the same 2D mistake a real VLM makes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from egoloc_jax.synth import palette

__all__ = [
    "ContactState",
    "PerceptionParams",
    "classify_pixels",
    "judge_contact",
]

OBJECT_NAMES = ("red", "blue", "green", "yellow", "purple", "cyan", "magenta")


def _hue_deg(rgb: tuple[int, int, int]) -> float:
    r, g, b = (c / 255.0 for c in rgb)
    mx, mn = max(r, g, b), min(r, g, b)
    d = mx - mn
    if d == 0:
        return 0.0
    if mx == r:
        h = ((g - b) / d) % 6.0
    elif mx == g:
        h = (b - r) / d + 2.0
    else:
        h = (r - g) / d + 4.0
    return (60.0 * h) % 360.0


SKIN_HUE = _hue_deg(palette.SKIN)
OBJECT_HUES = np.array([_hue_deg(c) for c in palette.OBJECT_COLOURS], dtype=np.float32)


@dataclass(frozen=True)
class PerceptionParams:
    """Thresholds of the colour classifiers and of the contact test.

    Hue is in degrees, saturation and value in [0, 1]. Pixel sizes are for a 480-pixel short side
    and scale with the picture, so that grid tiles and crops are judged alike.
    """

    skin_hue_halfwidth: float = 13.0
    skin_sat_min: float = 0.18
    skin_sat_max: float = 0.58
    skin_val_min: float = 0.18
    object_sat_min: float = 0.45
    object_val_min: float = 0.16
    object_hue_tolerance: float = 22.0
    touch_radius_px: float = 3.0
    min_touch_radius_px: float = 2.0
    open_radius_px: float = 1.5
    min_skin_fraction: float = 0.0015
    min_object_fraction: float = 0.0008
    # Contact: the object outline next to skin, as a fraction of its perimeter, and the angle around
    # the object's centre that the touching skin spans (fingers on opposite sides span about 180).
    min_touch_fraction: float = 0.06
    min_coverage_deg: float = 100.0
    # Or skin along this much of the outline, from any direction (a hand lying across the object).
    long_touch_fraction: float = 0.22
    # An object cut by the picture's edge (common in a hand crop) shows only part of its outline,
    # so the share of it next to skin overstates the touch: such objects need the grip test.
    cut_objects_need_grip: bool = True
    # Where skin meets an object, the rendering's antialiasing and the crop's enlargement leave a
    # band of blended colour, neither skin nor object, several pixels wide in an enlarged crop.
    # A blend of skin and an object colour keeps some saturation (even for a complementary blue),
    # while a real gap shows the neutral desk or wall: skin reaches through unclassified pixels
    # that are not neutral (and not so dark that their hue is noise), at most this far (per
    # 480 px). A gap of one source pixel can be bridged; that is not a gap a viewer would trust.
    # Pictures under bridge_min_scale * 480 px (short side) are not bridged: grid tiles of 3 x 3
    # and larger grids. It was 0.5, which left out the discriminator's pair of enlarged crops
    # (229 px after the JPEG size policy): there the band is 3 to 4 px, and skin closed on a
    # blue object read as apart (`python -m benchmarks.sim_perception`, 40 DeskTIL-like clips:
    # contact crops read apart 9.2% -> 6.1%, apart crops read as contact unchanged at 14.4%).
    bridge_sat_min: float = 0.15
    bridge_val_min: float = 0.25
    bridge_min_scale: float = 0.4
    bridge_px: float = 10.0
    # Pictures are judged at most this large (short side): a VLM sees a downscaled image too, the
    # discriminator's crops arrive enlarged, and the cost grows with the pixel count.
    max_short_side: int = 320


@dataclass(frozen=True)
class ContactState:
    """The hand-object state seen in one picture.

    `gap_px` is in the input picture's pixels. `score` is in [0, 1]; at least 0.5 means in contact, and the distance from 0.5 says how clear the
    picture is (the localizer's fallback picks the most ambiguous tile by it).
    """

    in_contact: bool
    score: float
    hand_visible: bool
    object_visible: bool
    gap_px: float
    touch_px: int
    coverage_deg: float
    object_name: str | None
    # Every object colour in the picture, and those the hand is in contact with (sorted names):
    # the discriminator tells "let go of one object, now over another" from "no change" by them.
    objects_seen: tuple[str, ...] = ()
    objects_touched: tuple[str, ...] = ()

    def describe(self) -> str:
        if not self.hand_visible:
            return "no hand visible"
        if not self.object_visible:
            return "the hand, with no object near it"
        name = self.object_name or "an"
        if self.in_contact:
            return f"fingers closed on the {name} object"
        if self.touch_px > 0:
            return f"the hand brushing the {name} object without gripping it"
        return f"the hand apart from the {name} object (gap about {self.gap_px:.0f} px)"


def _disk(radius: float) -> np.ndarray:
    r = max(1, round(radius))
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def classify_pixels(
    image_bgr: np.ndarray, params: PerceptionParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel classes of an 8-bit BGR image: (skin mask, object class index or -1).

    Hue and saturation do not change when shading scales a colour, which is why the classes are
    drawn in HSV rather than RGB.
    """
    skin, objects, _ = _classify_hsv(cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV_FULL), params)
    return skin, objects


def _classify_hsv(
    hsv: np.ndarray, params: PerceptionParams | None
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """classify_pixels on an HSV image, also returning the (S, V) planes. cv2.LUT and
    cv2.split are used because NumPy's fancy indexing of a strided hue plane was most of the
    classifier's time; the classes are the same."""
    p = params or PerceptionParams()
    hue, sat, val = cv2.split(hsv)
    skin_lut, object_lut = _hue_luts(p)
    skin = (
        cv2.LUT(hue, skin_lut.astype(np.uint8)).view(bool)
        & (sat >= round(p.skin_sat_min * 255))
        & (sat <= round(p.skin_sat_max * 255))
        & (val >= round(p.skin_val_min * 255))
    )
    saturated = (sat >= round(p.object_sat_min * 255)) & (val >= round(p.object_val_min * 255))
    objects = cv2.LUT(hue, object_lut.view(np.uint8)).view(np.int8)
    objects[~saturated] = -1
    return skin, objects, (sat, val)


def _hue_luts(p: PerceptionParams) -> tuple[np.ndarray, np.ndarray]:
    """Lookup tables from OpenCV's 8-bit full-range hue to the skin test and the object class:
    indexing a table is many times cheaper than per-pixel hue distances."""
    key = (p.skin_hue_halfwidth, p.object_hue_tolerance)
    cached = _LUT_CACHE.get(key)
    if cached is None:
        degrees = np.arange(256, dtype=np.float32) * (360.0 / 256.0)
        skin_dist = np.abs((degrees - SKIN_HUE + 180.0) % 360.0 - 180.0)
        dist = np.abs((degrees[:, None] - OBJECT_HUES + 180.0) % 360.0 - 180.0)
        nearest = np.argmin(dist, axis=1)
        ok = dist[np.arange(256), nearest] <= p.object_hue_tolerance
        cached = (skin_dist <= p.skin_hue_halfwidth, np.where(ok, nearest, -1).astype(np.int8))
        _LUT_CACHE[key] = cached
    return cached


_LUT_CACHE: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}


def _components(opened: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """cv2.connectedComponentsWithStats (8-connected) over the box holding the mask's pixels,
    with labels, stats and centroids in the whole picture's coordinates: a class's pixels fill a
    small part of the picture, and labelling only that part is most of the saving."""
    bx, by, bw, bh = cv2.boundingRect(opened)
    labels = np.zeros(opened.shape, dtype=np.int32)
    # OpenCV labels 2 x 2 blocks in raster order: a box on even coordinates keeps its blocks, and
    # so the order of the labels (which breaks ties between equally good components).
    bw, bh = bw + (bx & 1), bh + (by & 1)
    bx, by = bx & ~1, by & ~1
    if bw == 0 or bh == 0:
        return (
            1,
            labels,
            np.array([[0, 0, *opened.shape[::-1], opened.size]], np.int32),
            np.zeros((1, 2)),
        )
    n, box_labels, stats, centroids = cv2.connectedComponentsWithStats(
        opened[by : by + bh, bx : bx + bw], connectivity=8
    )
    labels[by : by + bh, bx : bx + bw] = box_labels
    stats[1:, cv2.CC_STAT_LEFT] += bx
    stats[1:, cv2.CC_STAT_TOP] += by
    # OpenCV's centroid is (sum of coordinates) / area: rebuild the whole picture's sums from the
    # box's (exact integers), so that the centroids match a whole-picture labelling bit for bit.
    area = stats[1:, cv2.CC_STAT_AREA].astype(np.float64)[:, None]
    sums = np.rint(centroids[1:] * area) + area * np.array([bx, by], dtype=np.float64)
    centroids[1:] = sums / area
    return n, labels, stats, centroids


def _clean(mask: np.ndarray, open_kernel: np.ndarray, min_area: int) -> np.ndarray:
    """Opening, then dropping small components: this removes JPEG colour fringes at edges, thin
    strokes of tile numbers and grid borders, and speckle noise."""
    opened = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, open_kernel)
    n, labels, stats, _ = _components(opened)
    keep = np.zeros(n, dtype=bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return keep[labels]


def _bridged(
    sat_val: tuple[np.ndarray, np.ndarray],
    skin: np.ndarray,
    objects: np.ndarray,
    p: PerceptionParams,
    scale: float,
) -> np.ndarray:
    """Skin grown through the blended band where it meets an object (uint8 mask)."""
    tinted = (sat_val[0] >= round(p.bridge_sat_min * 255)) & (
        sat_val[1] >= round(p.bridge_val_min * 255)
    )
    band = (tinted & (objects < 0) & ~skin).astype(np.uint8)
    grown = skin.astype(np.uint8)
    step = np.ones((3, 3), np.uint8)
    # In small pictures (grid tiles, low-resolution frames) the blend is a pixel or two, which the
    # touch radius covers, while JPEG's colour bleed tints a narrow real gap: no bridge there.
    steps = round(p.bridge_px * scale) if scale >= p.bridge_min_scale else 0
    for _ in range(steps):
        grown = cv2.dilate(grown, step) & (band | grown)
    return grown


def _coverage_deg(ys: np.ndarray, xs: np.ndarray, cy: float, cx: float) -> float:
    """The smallest arc around (cy, cx) holding every touching pixel, in degrees."""
    if ys.size == 0:
        return 0.0
    angles = np.sort(np.degrees(np.arctan2(ys - cy, xs - cx)) % 360.0)
    gaps = np.diff(np.concatenate([angles, angles[:1] + 360.0]))
    return float(360.0 - gaps.max())


def judge_contact(image_bgr: np.ndarray, params: PerceptionParams | None = None) -> ContactState:
    """Judge whether the hand in one picture (a frame, a crop or a grid tile) touches an object."""
    p = params or PerceptionParams()
    h, w = image_bgr.shape[:2]
    to_input = 1.0  # working pixels -> the input's pixels, so gaps are reported in the input's
    if min(h, w) > p.max_short_side:
        f = p.max_short_side / min(h, w)
        size = (max(1, round(w * f)), max(1, round(h * f)))
        image_bgr = cv2.resize(image_bgr, size, interpolation=cv2.INTER_AREA)
        to_input = min(h, w) / p.max_short_side
        h, w = image_bgr.shape[:2]
    scale = max(min(h, w), 1) / 480.0
    area = h * w
    skin_raw, obj_raw, sat_val = _classify_hsv(cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV_FULL), p)
    open_kernel = _disk(max(1.0, p.open_radius_px * scale))
    skin = _clean(skin_raw, open_kernel, max(12, round(p.min_skin_fraction * area)))
    hand_visible = bool(skin.any())

    min_obj = max(12, round(p.min_object_fraction * area))
    # JPEG leaves a band of one or two unclassified pixels where skin meets an object, whatever
    # the scale, so the reach is never under the band's width.
    touch_kernel = _disk(max(p.min_touch_radius_px, p.touch_radius_px * scale))
    skin_near = cv2.dilate(_bridged(sat_val, skin, obj_raw, p, scale), touch_kernel).astype(bool)
    erode_kernel = np.ones((3, 3), np.uint8)

    best: tuple[float, int, float, str | None] = (0.0, 0, 0.0, None)
    seen: set[str] = set()
    touched: set[str] = set()
    any_object = np.zeros((h, w), dtype=bool)
    counts = np.bincount((obj_raw.ravel().astype(np.int16) + 1), minlength=len(OBJECT_NAMES) + 1)
    for cls in np.nonzero(counts[1:] >= min_obj)[0]:
        opened = cv2.morphologyEx((obj_raw == cls).astype(np.uint8), cv2.MORPH_OPEN, open_kernel)
        n, labels, stats, centroids = _components(opened)
        for i in range(1, n):
            x, y, bw, bh, comp_area = stats[i]
            if comp_area < min_obj:
                continue
            # Work inside the component's box (one pixel wider for the outline): whole-image
            # masks per component would cost most of the time.
            y0, x0 = max(y - 1, 0), max(x - 1, 0)
            y1, x1 = min(y + bh + 1, h), min(x + bw + 1, w)
            comp = labels[y0:y1, x0:x1] == i
            any_object[y0:y1, x0:x1] |= comp
            seen.add(OBJECT_NAMES[int(cls)])
            eroded = cv2.erode(comp.astype(np.uint8), erode_kernel, borderValue=1).astype(bool)
            boundary = comp & ~eroded
            perimeter = max(int(boundary.sum()), 1)
            if p.cut_objects_need_grip:
                # The outline hidden beyond the picture's edge still counts in the share touched.
                edge = np.zeros_like(comp)
                if y0 == 0:
                    edge[0, :] = True
                if x0 == 0:
                    edge[:, 0] = True
                if y1 == h:
                    edge[-1, :] = True
                if x1 == w:
                    edge[:, -1] = True
                perimeter += int((comp & edge).sum())
            ys, xs = np.nonzero(boundary & skin_near[y0:y1, x0:x1])
            if ys.size == 0:
                continue
            cx, cy = centroids[i]
            coverage = _coverage_deg(ys + float(y0), xs + float(x0), cy, cx)
            fraction = ys.size / perimeter
            quality = 0.5 * min(1.0, fraction / (2.0 * p.min_touch_fraction)) + 0.5 * min(
                1.0, coverage / (1.5 * p.min_coverage_deg)
            )
            closed = fraction >= p.min_touch_fraction and coverage >= p.min_coverage_deg
            cut = x <= 0 or y <= 0 or x + bw >= w or y + bh >= h
            lying_across = fraction >= p.long_touch_fraction and not (
                cut and p.cut_objects_need_grip
            )
            if closed or lying_across:
                score = 0.5 + 0.5 * quality
                touched.add(OBJECT_NAMES[int(cls)])
            else:
                score = 0.38 + 0.11 * quality
            if score > best[0]:
                best = (score, int(ys.size), coverage, OBJECT_NAMES[int(cls)])

    object_visible = bool(any_object.any())
    if best[1] > 0:
        gap = 0.0  # touching: no gap to measure
    elif hand_visible and object_visible:
        free = (~any_object).astype(np.uint8)
        dist = cv2.distanceTransform(free, cv2.DIST_L2, 3)
        skin_ys, skin_xs = np.nonzero(skin)
        closest = int(np.argmin(dist[skin_ys, skin_xs]))
        gap = float(dist[skin_ys[closest], skin_xs[closest]])
    else:
        gap = math.inf

    score, touch_px, coverage, name = best
    if touch_px == 0:
        if math.isfinite(gap):
            diag = math.hypot(h, w)
            score = 0.36 * math.exp(-gap / (0.08 * diag))
            # Name the nearest object's colour for the reasoning text.
            oys, oxs = np.nonzero(any_object)
            d2 = (oys - skin_ys[closest]) ** 2 + (oxs - skin_xs[closest]) ** 2
            j = int(np.argmin(d2))
            name = OBJECT_NAMES[int(obj_raw[oys[j], oxs[j]])]
        else:
            score = 0.0
    return ContactState(
        in_contact=score >= 0.5,
        score=float(score),
        hand_visible=hand_visible,
        object_visible=object_visible,
        gap_px=0.0 if touch_px else gap * to_input,
        touch_px=touch_px,
        coverage_deg=coverage,
        object_name=name,
        objects_seen=tuple(sorted(seen)),
        objects_touched=tuple(sorted(touched)),
    )
