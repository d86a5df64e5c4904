"""Comfort braking: the service braking curve with its short plateaus bridged.

A braking curve E(s) that descends onto a lower limit (descent A), runs level along it (the
plateau) and descends again shortly after (descent B, to the stop or to a further drop) makes
a train that follows it brake, ease off and brake again: two changes of the acceleration of
about the braking deceleration each, which is most of the average jerk (Eq. 16) of a short
section's plan. The bridge replaces that part by one constant deceleration d: the line in
(s, E) through the plateau's start (s_p, E_p) and tangent to the curve beyond it,

    L(s) = E_p - d (s - s_p),   d = max over s > s_p of (E_p - E(s)) / (s - s_p),

and the curve becomes min(E, L) up to the tangent point. Before s_p, L rises more gently than
descent A, so a train meets it with one brake onset, brakes at d through the plateau and then
at B's deceleration (an increase, never an easing). The bridge costs running time (L lies
under the curve); a plateau is bridged only where d is at least `ratio` times the steepest
deceleration it replaces (descent A's where it reaches the plateau, B's up to the tangent
point): a short plateau between two braking curves, at a small cost in time.
"""
from __future__ import annotations

import numpy as np

DESCENT_MPS2 = 0.2   # a cell descends (brakes) where E falls faster than this per metre;
                     # a limit curve's gentle drift (Sec. 4.1 safety limits) stays a plateau


def bridge_plateaus(curve_e: np.ndarray, ds_m: float, ratio: float) -> np.ndarray:
    """`curve_e` (E = v^2/2 on a grid of step `ds_m`) with every plateau between two descents
    bridged where the bridge's deceleration is >= `ratio` times the steepest it replaces (module
    docstring), the last plateau first; the result is never above `curve_e`."""
    out = np.array(curve_e, dtype=float)
    n = len(out) - 1

    def descents() -> np.ndarray:
        return (out[:-1] - out[1:]) > DESCENT_MPS2 * ds_m

    falls = descents()
    k = n - 1
    while k > 0:
        # the last descent B at or before cell k, its first cell, the plateau before it and
        # the descent A that ends at the plateau's start p
        while k > 0 and not falls[k]:
            k -= 1
        while k > 0 and falls[k - 1]:
            k -= 1
        p = k
        while p > 0 and not falls[p - 1]:
            p -= 1
        if p == 0 or p == k:            # no descent A before it, or no plateau
            k = p - 1
            continue
        beyond = np.arange(p + 1, n + 1)
        slopes = (out[p] - out[beyond]) / ((beyond - p) * ds_m)
        tangent = int(np.argmax(slopes))
        d_bridge = float(slopes[tangent])
        end = int(beyond[tangent])
        steepest = float(np.max(out[p - 1:end] - out[p:end + 1])) / ds_m
        if d_bridge >= ratio * steepest:
            line = out[p] - d_bridge * (np.arange(end + 1) - p) * ds_m
            touch = out[end]                 # the tangent point (rounding kept off it)
            out[:end + 1] = np.minimum(out[:end + 1], line)
            out[end] = touch
            falls = descents()
        k = p - 1
    return out
