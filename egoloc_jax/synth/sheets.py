"""Contact sheets: a labelled grid of frames of one clip spanning reach, contact, carry, release."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egoloc_jax.io.types import Clip

__all__ = ["contact_sheet", "sheet_frames", "write_contact_sheets"]


def sheet_frames(num_frames: int, contact: int, separation: int, count: int = 12) -> list[int]:
    """Frames around the events: reach, the frames either side of contact and separation, carry."""
    picks = {
        0,
        contact - 3,
        contact - 2,
        contact - 1,
        contact,
        contact + 1,
        (contact + separation) // 2,
        separation - 1,
        separation,
        separation + 1,
        separation + 3,
        num_frames - 1,
    }
    picks = sorted(f for f in picks if 0 <= f < num_frames)
    extra = iter(np.linspace(0, num_frames - 1, 2 * count).astype(int))
    while len(picks) < count:
        f = int(next(extra, num_frames - 1))
        if f not in picks:
            picks = sorted([*picks, f])
        elif len(picks) >= num_frames:
            break
    return picks[:count]


def contact_sheet(
    clip: Clip, in_contact: np.ndarray, frames: list[int], *, cols: int = 4, title: str = ""
) -> np.ndarray:
    """An RGB uint8 grid; each tile labelled with its frame index and the true in-contact state."""
    import cv2

    h, w = clip.meta.height, clip.meta.width
    band = 18
    rows = (len(frames) + cols - 1) // cols
    top = 22 if title else 0
    sheet = np.full((top + rows * (h + band), cols * w, 3), 255, np.uint8)
    if title:
        cv2.putText(sheet, title, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for i, f in enumerate(frames):
        r, c = divmod(i, cols)
        y, x = top + r * (h + band), c * w
        sheet[y + band : y + band + h, x : x + w] = clip.rgb[f]
        touching = bool(in_contact[f])
        colour = (200, 0, 0) if touching else (0, 110, 0)
        label = f"t={f}  {'IN CONTACT' if touching else 'no contact'}"
        cv2.putText(
            sheet, label, (x + 4, y + 13), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA
        )
    return sheet


def write_contact_sheets(
    out: str | Path, *, seed: int = 0, size: tuple[int, int] = (424, 240), search: int = 60
) -> list[Path]:
    """Write sheet_low.png, sheet_mid.png, sheet_high.png: one desktil clip per clutter level.

    Each uses the first clip index of that level (of `seed`'s corpus) drawn without a rare case.
    """
    import cv2

    from egoloc_jax.synth.clip import clip_rng, generate_clip, resolve_clutter
    from egoloc_jax.synth.plan import make_plan

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for level in ("low", "mid", "high"):
        index = None
        for i in range(search):
            if resolve_clutter(None, i) != level:
                continue
            plan = make_plan("desktil", clip_rng(seed, "desktil", i), clutter=level)
            if plan.rare_drawn is None:
                index = i
                break
        if index is None:
            raise RuntimeError(f"no ordinary {level} clip among the first {search} indices")
        clip, gt = generate_clip("desktil", index, seed, clutter=level, size=size)
        c = clip.annotations.contact[0]
        s = clip.annotations.separation[0]
        frames = sheet_frames(clip.meta.num_frames, c, s)
        title = (
            f"{clip.name} seed={seed} clutter={level}: contact t={c}, separation t={s} (synthetic)"
        )
        img = contact_sheet(clip, gt.in_contact, frames, title=title)
        path = out / f"sheet_{level}.png"
        cv2.imwrite(str(path), img[:, :, ::-1])
        written.append(path)
    return written
