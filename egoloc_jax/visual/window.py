"""The N_adj^2 frames shown around an anchor (the paper's Sec. 3.4, "adjacent frames").

The window holds the anchor and N_adj^2 - 1 neighbours, placed symmetrically about it. When the count
of neighbours is odd (N_adj even: 3 for N_adj = 2, 15 for N_adj = 4) the later side gets the extra
frame: `(n - 1) // 2` frames before the anchor and `n // 2` after, so the anchor sits at tile
`(n + 1) // 2` (1-based). That is where the paper puts it: with N_adj = 4 its Fig. 3 shows the anchor
at number 8 of 16; with N_adj = 3 it is the centre tile 5; with N_adj = 2 it is tile 2 of 4.

Near the ends of the clip the window shifts (keeping its length) to stay inside [0, T), so the anchor
moves off centre. A clip shorter than N_adj^2 frames shows every frame once, in order, then repeats
its last frame to fill the grid: the tiles stay in non-decreasing time order, and `frames` (tile k
holds `frames[k - 1]`) says which tiles are repeats.

"Adjacent" is read as consecutive frames (stride 1), the paper's: its Sec. 3.4 speaks of "consecutive
visually similar frames", and its uniform fallback spaces anchors by the grid's frame count, so
that consecutive windows tile the clip. `stride` > 1 is an opt-in deviation for high frame rates
(a window in seconds rather than frames; docs/manitil_notes.md): tiles are `stride` frames apart,
on the anchor's lattice, so the anchor is always a tile. Near the ends the window shifts by whole
strides; where the clip is too short for the span the stride shrinks, down to 1.
"""

from __future__ import annotations

from dataclasses import dataclass

N_ADJ_MIN = 2
N_ADJ_MAX = 6

__all__ = ["N_ADJ_MAX", "N_ADJ_MIN", "Window", "window_frames"]


@dataclass(frozen=True)
class Window:
    """Frames of one grid, in time order. Tile k (1-based, row-major) holds `frames[k - 1]`."""

    anchor: int
    n_adj: int
    frames: tuple[int, ...]
    anchor_tile: int

    @property
    def rows(self) -> int:
        return self.n_adj

    @property
    def cols(self) -> int:
        return self.n_adj

    @property
    def n_tiles(self) -> int:
        return len(self.frames)

    @property
    def first(self) -> int:
        """The earlier boundary frame (the discriminator's left crop)."""
        return self.frames[0]

    @property
    def last(self) -> int:
        """The later boundary frame (the discriminator's right crop)."""
        return self.frames[-1]

    def tile_frame(self, tile: int) -> int:
        """The frame index shown in 1-based `tile`; ValueError (field `frame`) when out of range."""
        if isinstance(tile, bool) or not isinstance(tile, int) or not 1 <= tile <= self.n_tiles:
            raise ValueError(f"frame: expected a tile number in 1..{self.n_tiles}, got {tile!r}")
        return self.frames[tile - 1]

    def transition_frame(self, tile: int) -> int:
        """The frame reported for a transition the localizer placed in 1-based `tile`.

        The localizer names the first tile showing the new state, so the transition lies after the
        previous tile's frame and at or before this one. For consecutive tiles that is the tile's
        own frame; for strided tiles (`window_frames(stride=...)`) it is the middle of that span,
        which halves the worst error of reporting the tile's frame."""
        frame = self.tile_frame(tile)
        if tile == 1:
            return frame
        return (self.frames[tile - 2] + 1 + frame) // 2

    def tile_map(self) -> dict[int, int]:
        """{tile: frame} for the JSON sidecar and the results' call log."""
        return {k + 1: f for k, f in enumerate(self.frames)}


def window_frames(anchor: int, n_adj: int, num_frames: int, *, stride: int = 1) -> Window:
    """The N_adj^2 frames centred on `anchor`, `stride` frames apart, shifted to stay inside
    [0, num_frames)."""
    if isinstance(n_adj, bool) or not isinstance(n_adj, int) or not N_ADJ_MIN <= n_adj <= N_ADJ_MAX:
        raise ValueError(f"n_adj: expected an integer in {N_ADJ_MIN}..{N_ADJ_MAX}, got {n_adj!r}")
    if int(num_frames) <= 0:
        raise ValueError(f"num_frames: expected a positive frame count, got {num_frames!r}")
    if not 0 <= int(anchor) < int(num_frames):
        raise ValueError(f"anchor: frame {anchor!r} is outside [0, {num_frames})")
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ValueError(f"stride: expected a positive integer frame count, got {stride!r}")
    anchor, num_frames = int(anchor), int(num_frames)
    n = n_adj * n_adj
    if num_frames >= n:
        frames = ()
        for step in range(stride, 0, -1):
            # The anchor's tile index j (0-based): the window's start anchor - step * j must be
            # >= 0 and its end anchor + step * (n - 1 - j) < num_frames. As central as that allows.
            lo = max(0, n - 1 - (num_frames - 1 - anchor) // step)
            hi = min(n - 1, anchor // step)
            if lo <= hi:
                start = anchor - step * min(max((n - 1) // 2, lo), hi)
                frames = tuple(range(start, start + step * n, step))
                break  # step 1 always fits a clip of at least n frames
    else:
        frames = tuple(range(num_frames)) + (num_frames - 1,) * (n - num_frames)
    return Window(anchor=anchor, n_adj=n_adj, frames=frames, anchor_tile=frames.index(anchor) + 1)
