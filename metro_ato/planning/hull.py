"""The lower convex hull of an energy-versus-running-time curve."""
from __future__ import annotations

import numpy as np


def lower_hull_indices(time_s: np.ndarray, energy_j: np.ndarray) -> np.ndarray:
    """Indices of the vertices of the lower convex hull of the points (time_s, energy_j), time
    increasing (monotone chain); of points at one time the lowest is kept."""
    t, e = time_s, energy_j
    keep: list[int] = []
    for i in range(len(t)):
        if keep and abs(t[i] - t[keep[-1]]) <= 1e-9:
            if e[i] >= e[keep[-1]]:
                continue
            keep.pop()
        while len(keep) >= 2:
            a, b = keep[-2], keep[-1]
            cross = (t[b] - t[a]) * (e[i] - e[a]) - (e[b] - e[a]) * (t[i] - t[a])
            if cross > 0:
                break
            keep.pop()
        keep.append(i)
    return np.array(keep, dtype=int)
