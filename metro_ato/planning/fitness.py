"""Fitness of Eq. 18, f = E + R_t + R_com, for a whole population at once.

E is the traction work (Eq. 11-13), or with the objective "net" the net electrical energy
plus `Track.net_offset_j` (so that f stays >= 0 for the roulette of Eq. 21). The penalties
(Eq. 15 and 17) are Gaussian-shaped in the error and scaled by the energy of the fastest
profile E_ref (see `Penalties`): as printed in the paper they are of order 1 against E of
order 1e5 kJ and would not constrain anything.
Exponents are capped and continued linearly, so hopeless candidates (a stall, a trip ten times
too long) stay ordered and finite.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from metro_ato.planning.decoding import Batch, Encoding, decode
from metro_ato.planning.problem import Penalties, PlanningProblem

EXPONENT_CAP = 30.0


def _gaussian_penalty(x2: np.ndarray, rho: float) -> np.ndarray:
    """exp(rho x^2) - 1, continued linearly past rho x^2 = EXPONENT_CAP."""
    z = rho * x2
    capped = np.minimum(z, EXPONENT_CAP)
    return np.expm1(capped) + np.exp(EXPONENT_CAP) * np.maximum(z - EXPONENT_CAP, 0.0)


def punctuality_penalty_j(time_error_s: np.ndarray, penalties: Penalties,
                          energy_scale_j: float) -> np.ndarray:
    """R_t (Eq. 15) for T_error = T_D - T_R (Eq. 14)."""
    x = np.asarray(time_error_s, dtype=float) / penalties.max_time_error_s
    return energy_scale_j * _gaussian_penalty(x * x, penalties.punctuality_rho)


def comfort_penalty_j(peak_jerk_mps3: np.ndarray, penalties: Penalties,
                      energy_scale_j: float) -> np.ndarray:
    """R_com (Eq. 17): zero below f J_d, 10 E_ref at J_d (with the default rho)."""
    free = penalties.comfort_free_fraction * penalties.max_jerk_mps3
    x = np.maximum(np.asarray(peak_jerk_mps3, dtype=float) - free, 0.0) / (
        penalties.max_jerk_mps3 - free)
    return energy_scale_j * _gaussian_penalty(x * x, penalties.comfort_rho)


def average_jerk_mps3(a_mps2: np.ndarray, trip_time_s: float) -> np.ndarray:
    """J_avg of decoded profiles (P, n cells): the total variation of the cells'
    accelerations, as metrics.average_jerk_mps3 reads the profile (Eq. 16), over the trip
    time T_D (over its own running time a late profile would look smoother)."""
    return np.sum(np.abs(np.diff(np.asarray(a_mps2, dtype=float), axis=1)), axis=1) / trip_time_s


def average_jerk_penalty_j(average_jerk: np.ndarray, penalties: Penalties,
                           energy_scale_j: float) -> np.ndarray:
    """R_com's shape (Eq. 17) on J_avg against `max_average_jerk_mps3` (0 when infinite)."""
    bound = penalties.max_average_jerk_mps3
    if not np.isfinite(bound):
        return np.zeros(np.shape(average_jerk))
    free = penalties.comfort_free_fraction * bound
    x = np.maximum(np.asarray(average_jerk, dtype=float) - free, 0.0) / (bound - free)
    return energy_scale_j * _gaussian_penalty(x * x, penalties.comfort_rho)


@dataclass(frozen=True)
class Scored:
    """Fitness (Eq. 18) of a batch of decision vectors with their decoded profiles."""
    fitness_j: np.ndarray
    batch: Batch


def score(problem: PlanningProblem, u: np.ndarray) -> Scored:
    """Decode the population u (P, D) and return its fitness [J] (Eq. 18)."""
    batch = decode(problem, u)
    scale = problem.track.energy_scale_j
    r_t = punctuality_penalty_j(problem.trip_time_s - batch.time_s, problem.penalties, scale)
    r_c = comfort_penalty_j(batch.peak_jerk_mps3, problem.penalties, scale)
    if np.isfinite(problem.penalties.max_average_jerk_mps3):
        r_c = r_c + average_jerk_penalty_j(average_jerk_mps3(batch.a_mps2, problem.trip_time_s),
                                           problem.penalties, scale)
    return Scored(batch.objective_j + problem.track.net_offset_j + r_t + r_c, batch)


class Objective:
    """Counts evaluations against a budget; what every search method calls."""

    def __init__(self, problem: PlanningProblem, budget: int) -> None:
        self.problem = problem
        self.budget = int(budget)
        self.nfev = 0
        self.dim = Encoding.for_track(problem.track).dim
        self.last_time_s = np.empty(0)

    def structural_genes(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the genes a structural move sets to 1 (cruise speed at the section's top,
        no coast) and of the coast-strategy genes it flips (decoding.py)."""
        enc = Encoding.for_track(self.problem.track)
        s = enc.n_pieces
        return np.arange(0, 2 * s), np.arange(2 * s, 2 * s + len(enc.drops))

    @property
    def remaining(self) -> int:
        return self.budget - self.nfev

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Fitness of u (P, D) in units of E_ref (so 1/(1+f) of Eq. 21 discriminates)."""
        u = np.atleast_2d(u)
        self.nfev += u.shape[0]
        scored = score(self.problem, u)
        self.last_time_s = scored.batch.time_s   # running times of the last batch
        return scored.fitness_j / self.problem.track.energy_scale_j

