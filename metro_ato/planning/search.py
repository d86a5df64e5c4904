"""What every population search shares: the result record and the stop rule."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

# callback(nit, nfev, best_fitness) -> True to stop early
Callback = Optional[Callable[[int, int, float], Optional[bool]]]


@dataclass
class Progress:
    """Best-so-far bookkeeping and the convergence history (nfev, best fitness)."""

    callback: Callback = None
    best_x: np.ndarray | None = None
    best_f: float = np.inf
    nit: int = 0
    history: list[tuple[int, float]] = field(default_factory=list)
    stopped_by_callback: bool = False

    def offer(self, x: np.ndarray, f: np.ndarray) -> None:
        i = int(np.argmin(f))
        if f[i] < self.best_f:
            self.best_f, self.best_x = float(f[i]), np.array(x[i], dtype=float)

    def end_iteration(self, nfev: int) -> bool:
        """Record an iteration; True when the callback asks to stop."""
        self.nit += 1
        self.history.append((nfev, self.best_f))
        if self.callback is not None and self.callback(self.nit, nfev, self.best_f):
            self.stopped_by_callback = True
        return self.stopped_by_callback


@dataclass(frozen=True)
class SearchOutcome:
    """What a population search returns: the best vector, its fitness and why it stopped."""
    x: np.ndarray
    fun: float            # in units of E_ref
    nit: int
    nfev: int
    history: tuple[tuple[int, float], ...]
    message: str


def outcome(progress: Progress, nfev: int, budget: int) -> SearchOutcome:
    """The search outcome of `progress` after `nfev` of `budget` evaluations."""
    why = ("stopped by the callback" if progress.stopped_by_callback
           else f"evaluation budget used ({nfev} of {budget})")
    return SearchOutcome(progress.best_x, progress.best_f, progress.nit, nfev,
                         tuple(progress.history), why)
