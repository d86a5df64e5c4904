"""Batch pattern search around the best source: RR-ABC's local refinement step.

Our addition to the paper's RR-ABC (Sec. 4.3 leaves the end game to the onlookers' shrinking
radius): the last `refine_share` of the evaluation budget polishes the best decision vector.
Each iteration evaluates one batch around the incumbent x:

* x +- delta_d e_d along every dimension d (a compass search);
* the same moves compensated in time: most single-gene changes move the running time, and the
  punctuality penalty then hides what they would save. With the finite-difference slopes
  g_d = dT_R/du_d of the previous batch, the move of gene d is paired with a change of the gene
  c with the steepest slope that cancels its time change, x +- delta_d (e_d - g_d / g_c e_c),
  so the search can walk along the valley T_R = T_D;
* two steps along the last successful move (x + m, x + 2 m).

The best candidate is accepted if it improves. Steps of the genes that moved double (to at most
MAX_STEP), all others halve (to at least MIN_STEP). It spends exactly the evaluations it is given.
"""
from __future__ import annotations

import numpy as np

from metro_ato.planning.search import Progress

MIN_STEP = 1e-3
MAX_STEP = 0.25


def _jumps(x: np.ndarray, jumps: tuple[np.ndarray, np.ndarray],
           slope: np.ndarray | None) -> np.ndarray:
    """Structural moves: each cruise and coast gene set to 1 (top speed, no coast) and each
    strategy gene flipped (x1 <-> x2), time-compensated with the steepest other gene when
    slopes are known."""
    to_one, strategy = jumps
    out = []
    for d in to_one:
        y = x.copy()
        y[d] = 1.0
        out.append(y)
    for d in strategy:
        y = x.copy()
        y[d] = 1.0 - y[d] if abs(y[d] - 0.5) > 0.05 else (0.25 if y[d] >= 0.5 else 0.75)
        out.append(y)
    out = np.array(out).reshape(-1, len(x))
    if slope is not None and len(out):
        for y, d in zip(out, list(to_one) + list(strategy)):
            others = np.abs(slope).copy()
            others[d] = 0.0
            c = int(np.argmax(others))
            if others[c] > 1e-9:
                y[c] -= slope[d] * (y[d] - x[d]) / slope[c]
    return out


def pattern_search(objective, progress: Progress, x0: np.ndarray, f0: float, budget: int,
                   step: float, jumps: tuple[np.ndarray, np.ndarray] | None = None
                   ) -> tuple[np.ndarray, float]:
    """Refine x0 (fitness f0) with at most `budget` evaluations; returns the best point.
    `jumps`: (genes set to 1, strategy genes) for the structural moves, or None."""
    dim = len(x0)
    x, f = np.array(x0, dtype=float), float(f0)
    delta = np.full(dim, step)
    move = np.zeros(dim)
    eye = np.eye(dim)
    slope = None
    while budget > 0 and objective.remaining > 0:
        plus, minus = x + delta[:, None] * eye, x - delta[:, None] * eye
        parts = [plus, minus]
        if slope is not None:
            c = int(np.argmax(np.abs(slope)))
            if abs(slope[c]) > 1e-9:
                comp = eye.copy()
                comp[:, c] -= slope / slope[c]
                comp[c] = 0.0
                parts += [x + delta[:, None] * comp, x - delta[:, None] * comp]
        if np.any(move):
            parts += [(x + move)[None], (x + 2.0 * move)[None]]
        if jumps is not None:
            parts.append(_jumps(x, jumps, slope))
        cand = np.clip(np.vstack(parts), 0.0, 1.0)
        cand = cand[:min(len(cand), budget, objective.remaining)]
        fc = objective(cand)
        times = objective.last_time_s
        budget -= len(cand)
        progress.offer(cand, fc)
        if len(cand) >= 2 * dim:
            span = (cand[:dim] - cand[dim:2 * dim])[np.arange(dim), np.arange(dim)]
            slope = np.where(span > 0, (times[:dim] - times[dim:2 * dim])
                             / np.maximum(span, 1e-12), 0.0)
        i = int(np.argmin(fc))
        if fc[i] < f:
            move = cand[i] - x
            x, f = cand[i].copy(), float(fc[i])
            delta = np.where(np.abs(move) > 0, np.minimum(2.0 * delta, MAX_STEP), 0.5 * delta)
        else:
            move = np.zeros(dim)
            delta = 0.5 * delta
        delta = np.maximum(delta, MIN_STEP)
        if progress.end_iteration(objective.nfev):
            break
    return x, f
