"""Real-coded genetic algorithm, the baseline of Fig. 14.

Binary tournament selection, simulated binary crossover (SBX, distribution index eta_c) with
probability `crossover_prob`, polynomial mutation (eta_m) of each gene with probability
`mutation_rate / D`, and `elites` best individuals carried over unchanged. Each generation is
evaluated as one batch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from metro_ato.errors import require
from metro_ato.planning.search import Callback, Progress, SearchOutcome, outcome


@dataclass(frozen=True)
class GaSettings:
    """Population and SBX / polynomial-mutation settings of the GA baseline."""
    population: int = 40
    crossover_prob: float = 0.9
    eta_crossover: float = 15.0
    eta_mutation: float = 5.0
    mutation_rate: float = 3.0   # expected mutated genes per child
    elites: int = 2

    def __post_init__(self) -> None:
        owner = "GaSettings"
        require(self.population >= 4, "population", self.population, ">= 4", owner)
        require(0.0 <= self.crossover_prob <= 1.0, "crossover_prob", self.crossover_prob,
                "a probability", owner)
        require(self.eta_crossover > 0 and self.eta_mutation > 0, "eta",
                (self.eta_crossover, self.eta_mutation), "distribution indices > 0", owner)
        require(0 <= self.elites < self.population, "elites", self.elites,
                "0..population-1", owner)


def _sbx(p1: np.ndarray, p2: np.ndarray, eta: float, prob: float,
         rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    u = rng.random(p1.shape)
    beta = np.where(u <= 0.5, (2.0 * u) ** (1.0 / (eta + 1.0)),
                    (1.0 / (2.0 * (1.0 - u))) ** (1.0 / (eta + 1.0)))
    cross = (rng.random((p1.shape[0], 1)) < prob) & (rng.random(p1.shape) < 0.5)
    c1 = 0.5 * ((1 + beta) * p1 + (1 - beta) * p2)
    c2 = 0.5 * ((1 - beta) * p1 + (1 + beta) * p2)
    return (np.clip(np.where(cross, c1, p1), 0.0, 1.0),
            np.clip(np.where(cross, c2, p2), 0.0, 1.0))


def _polynomial_mutation(x: np.ndarray, eta: float, rate: float,
                         rng: np.random.Generator) -> np.ndarray:
    u = rng.random(x.shape)
    power = 1.0 / (eta + 1.0)
    # Each branch is only used where its base is >= 0; the clip keeps the other one finite.
    lo = np.maximum(2.0 * u + (1.0 - 2.0 * u) * (1.0 - x) ** (eta + 1.0), 0.0) ** power - 1.0
    hi = 1.0 - np.maximum(2.0 * (1.0 - u) + 2.0 * (u - 0.5) * x ** (eta + 1.0), 0.0) ** power
    delta = np.where(u < 0.5, lo, hi)
    mutate = rng.random(x.shape) < rate / x.shape[1]
    return np.clip(np.where(mutate, x + delta, x), 0.0, 1.0)


def genetic_algorithm(objective, rng: np.random.Generator, settings: GaSettings,
                      callback: Callback = None) -> SearchOutcome:
    """Minimise `objective` over the unit cube with a real-coded GA (the paper's baseline)."""
    progress = Progress(callback)
    n, dim = settings.population, objective.dim
    x = rng.uniform(0.0, 1.0, (min(n, objective.remaining), dim))
    f = objective(x)
    progress.offer(x, f)
    while objective.remaining > 0:
        size = min(n - settings.elites, objective.remaining)
        a, b = rng.integers(0, len(x), (2, size + size % 2))
        c, d = rng.integers(0, len(x), (2, size + size % 2))
        parents = np.where(f[a] <= f[b], a, b), np.where(f[c] <= f[d], c, d)
        c1, c2 = _sbx(x[parents[0]], x[parents[1]], settings.eta_crossover,
                      settings.crossover_prob, rng)
        children = np.vstack([c1, c2])[:size]
        children = _polynomial_mutation(children, settings.eta_mutation,
                                        settings.mutation_rate, rng)
        f_children = objective(children)
        progress.offer(children, f_children)
        elite = np.argsort(f)[:settings.elites]
        x = np.vstack([x[elite], children])
        f = np.concatenate([f[elite], f_children])
        if progress.end_iteration(objective.nfev):
            break
    return outcome(progress, objective.nfev, objective.budget)
