"""Shared jaxtyping vocabulary for the kernels (DESIGN.md section 5).

Dimension names, used the same way in every kernel:

- ``B``: clips in a batch;
- ``T``: frames of a clip (a padded length bucket; a valid length ``L <= T`` travels beside it);
- ``H W``: image rows and columns (pixels);
- ``N``: points (of a point cloud, or of a set of query times);
- ``M``: local minima (a static maximum count, padded, with a mask);
- ``K``: anchor candidates per minimum (``N_ac``).

The aliases are annotations only: the kernels do not runtime-check them (jaxtyping's checker
would cost time at every trace and nothing at run time). They document shapes for readers and
type checkers.
"""

from __future__ import annotations

from typing import TypeAlias

import jax
from jaxtyping import Array, Bool, Float, Int, Key, Shaped

__all__ = [
    "Array",
    "Bool",
    "BoolT",
    "Float",
    "FloatScalar",
    "FloatT",
    "Int",
    "IntScalar",
    "Key",
    "PRNGKey",
    "Shaped",
]

# Common one-clip shapes, named once so signatures stay short.
FloatT: TypeAlias = Float[Array, " T"]
BoolT: TypeAlias = Bool[Array, " T"]
FloatScalar: TypeAlias = Float[Array, ""]
IntScalar: TypeAlias = Int[Array, ""]
# A raw uint32[2] key or a new-style typed key; both are accepted by jax.random.
PRNGKey: TypeAlias = Key[Array, ""] | jax.Array
