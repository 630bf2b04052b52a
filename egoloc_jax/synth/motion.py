"""Minimum-jerk submovements (Flash and Hogan), the building block of every hand motion.

A path is a start value plus a sum of submovements, each a displacement that follows the
minimum-jerk profile over its own time window. Overlapping submovements blend into one smooth
motion whose speed dips, but need not stop, between them, as measured human reaches do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Path", "min_jerk", "min_jerk_rate"]


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Normalised minimum-jerk position 10 s^3 - 15 s^4 + 6 s^5 on s = clip(tau, 0, 1)."""
    s = np.clip(tau, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def min_jerk_rate(tau: np.ndarray) -> np.ndarray:
    """d/dtau of `min_jerk`: 30 s^2 (1 - s)^2, zero outside [0, 1]."""
    s = np.clip(tau, 0.0, 1.0)
    return 30.0 * s * s * (1.0 - s) ** 2


@dataclass
class Path:
    """start + sum of minimum-jerk submovements; `value` is the position at the end of all of them."""

    start: np.ndarray
    subs: list[tuple[float, float, np.ndarray]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.start = np.atleast_1d(np.asarray(self.start, dtype=np.float64)).copy()
        self.value = self.start.copy()

    def move_to(self, t0: float, duration: float, target: np.ndarray) -> float:
        """Add a submovement from the current end value to `target`; returns its end time."""
        target = np.atleast_1d(np.asarray(target, dtype=np.float64))
        self.subs.append((float(t0), float(duration), target - self.value))
        self.value = target.copy()
        return float(t0 + duration)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        out = np.broadcast_to(self.start, (*t.shape, self.start.size)).copy()
        for t0, dur, delta in self.subs:
            out += min_jerk((t - t0) / dur)[..., None] * delta
        return out
