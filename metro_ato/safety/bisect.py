"""Bisection on a speed at every grid point at once: the largest speed that passes a test."""
from __future__ import annotations

from typing import Callable

import numpy as np


def largest_passing_speed(passes: Callable[[np.ndarray], np.ndarray], upper_mps: np.ndarray,
                          iterations: int) -> np.ndarray:
    """Per grid point, the largest speed in [0, upper_mps] for which `passes` holds (to
    upper/2^iterations), assuming a speed passes when a higher one does; `upper_mps` itself
    where it passes, 0 where nothing above 0 does."""
    lo = np.zeros_like(upper_mps)
    hi = upper_mps.copy()
    good_hi = passes(hi)
    lo[good_hi] = hi[good_hi]
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        ok = passes(mid)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok | good_hi, hi, mid)
    return lo
