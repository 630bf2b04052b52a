"""Colours of the synthetic world.

The renderer paints with these, and the simulated VLM perceives with them, the way a real VLM knows
that hands are skin-coloured and that a red box is a red box. Skin is the only warm, low-saturation
colour in the scene: the desk, walls and shelves are neutral, and objects are saturated, so a pixel
classifier needs no side channel.
"""

from __future__ import annotations

RGB = tuple[int, int, int]

# Base albedo of the hand and forearm; shading scales it.
SKIN: RGB = (222, 170, 136)

# Neutral surfaces of the room.
DESK: RGB = (196, 196, 190)
WALL: RGB = (170, 176, 186)
SHELF: RGB = (96, 96, 102)
FLOOR: RGB = (120, 118, 116)

# Saturated object albedos, distinct in hue from each other and from skin.
OBJECT_COLOURS: tuple[RGB, ...] = (
    (200, 36, 40),  # red
    (36, 84, 204),  # blue
    (36, 160, 64),  # green
    (224, 196, 36),  # yellow
    (132, 56, 176),  # purple
    (32, 172, 184),  # cyan
    (204, 48, 148),  # magenta
)


# Added for the synthetic world's furniture; all neutral, so skin stays the only warm colour.
DARK: RGB = (34, 34, 38)  # monitor, keyboard: dark enough that the depth sensor drops them
CABINET: RGB = (150, 148, 144)
CEILING: RGB = (186, 188, 192)

OBJECT_COLOUR_NAMES: tuple[str, ...] = (
    "red",
    "blue",
    "green",
    "yellow",
    "purple",
    "cyan",
    "magenta",
)

__all__ = [
    "CABINET",
    "CEILING",
    "DARK",
    "DESK",
    "FLOOR",
    "OBJECT_COLOURS",
    "OBJECT_COLOUR_NAMES",
    "RGB",
    "SHELF",
    "SKIN",
    "WALL",
]
