"""Cruising-mode baseline (paper Sec. 6.3, Table 7): traction, cruise, brake, never coast.

One cruise speed v_c for the whole interval (capped by each section's top speed), found by a
vectorised bisection so that the running time meets T_D; the transitions use the same
jerk-limited decoding as the coast-mode profiles (jerk `jerk_mps3`).
"""
from __future__ import annotations

import numpy as np

from metro_ato.planning.decoding import CRUISE_LOW_FRACTION, JERK_RANGE_MPS3, Encoding, decode
from metro_ato.planning.problem import PlanningProblem

CRUISE_JERK_MPS3 = 0.8


def cruise_vector(problem: PlanningProblem, cruise_mps: np.ndarray,
                  jerk_mps3: float = CRUISE_JERK_MPS3) -> np.ndarray:
    """Decision vectors (one per cruise speed) of the cruising mode: no coast anywhere."""
    track = problem.track
    enc = Encoding.for_track(track)
    tops = np.array([top for _, _, top in enc.pieces])
    vc = np.atleast_1d(np.asarray(cruise_mps, dtype=float))[:, None]
    frac = np.minimum(vc / tops[None, :], 1.0)
    u = np.zeros((vc.shape[0], enc.dim))
    s = enc.n_pieces
    u[:, :s] = np.clip((frac - CRUISE_LOW_FRACTION) / (1.0 - CRUISE_LOW_FRACTION), 0.0, 1.0)
    u[:, s:2 * s] = 1.0
    lo, hi = JERK_RANGE_MPS3
    u[:, -1] = (jerk_mps3 - lo) / (hi - lo)
    return u


def solve_cruise(problem: PlanningProblem, rounds: int = 4, points: int = 32):
    """(decision vector, evaluations): the slowest uniform cruise speed that meets T_D."""
    track = problem.track
    tops = np.array([top for _, _, top in track.sections])
    lo, hi = CRUISE_LOW_FRACTION * float(tops.min()), float(tops.max())
    nfev = 0
    best = None
    for _ in range(rounds):
        speeds = np.linspace(lo, hi, points)
        u = cruise_vector(problem, speeds)
        batch = decode(problem, u)
        nfev += len(speeds)
        ok = (batch.time_s <= problem.trip_time_s) & ~batch.stalled
        if not ok.any():
            best = u[-1]
            break
        first = int(np.argmax(ok))
        best = u[first]
        if first == 0:
            break
        lo, hi = float(speeds[first - 1]), float(speeds[first])
    return best, nfev
