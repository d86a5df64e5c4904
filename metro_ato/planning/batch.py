"""Several seeds of one population method at once, sharing each fitness batch.

A benchmark runs a method over many seeds. Each search is sequential (its next batch depends on
its last), but the searches are independent, so `plan_many` runs one thread per seed and, each
round, decodes the pending batches of all live searches as one numpy batch: the decoding's
per-cell loop is paid once per round instead of once per seed. Every search sees exactly the
candidates and fitness values it would see alone (decoding is row-wise), so the results equal
those of `plan` seed by seed; only the wall times are shared (`wall_time_s` of each result is
the whole batch's, so time single runs with `plan`).
"""
from __future__ import annotations

import threading

import numpy as np

from metro_ato.planning.api import PlanResult, plan_with
from metro_ato.planning.fitness import Objective, score
from metro_ato.planning.problem import PlanningProblem


class _Pool:
    """Collects one batch per live search, then scores them together."""

    def __init__(self, problem: PlanningProblem, workers: int) -> None:
        self.problem = problem
        self.cond = threading.Condition()
        self.pending: dict[int, np.ndarray] = {}
        self.results: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.active = workers

    def evaluate(self, wid: int, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with self.cond:
            self.pending[wid] = u
            self._run_if_complete()
            while wid not in self.results:
                self.cond.wait()
            return self.results.pop(wid)

    def leave(self) -> None:
        with self.cond:
            self.active -= 1
            self._run_if_complete()

    def _run_if_complete(self) -> None:
        if not self.pending or len(self.pending) < self.active:
            return
        ids = list(self.pending)
        batches = [self.pending[i] for i in ids]
        scored = score(self.problem, np.vstack(batches))
        cuts = np.cumsum([len(b) for b in batches])[:-1]
        for i, fit, t in zip(ids, np.split(scored.fitness_j, cuts),
                             np.split(scored.batch.time_s, cuts)):
            self.results[i] = (fit, t)
        self.pending.clear()
        self.cond.notify_all()


class _SharedObjective(Objective):
    def __init__(self, problem: PlanningProblem, budget: int, pool: _Pool, wid: int) -> None:
        super().__init__(problem, budget)
        self.pool, self.wid = pool, wid

    def __call__(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_2d(u)
        self.nfev += u.shape[0]
        fit, self.last_time_s = self.pool.evaluate(self.wid, u)
        return fit / self.problem.track.energy_scale_j


def plan_many(problem: PlanningProblem, method: str, seeds: list[int],
              budget: int | None = None, **options) -> list[PlanResult]:
    """`plan(problem, method, rng=default_rng(seed), budget, **options)` for every seed, the
    fitness batches of all seeds decoded together (see module doc)."""
    problem.check_trip_time()   # builds the shared (cached) tables before the threads start
    problem.track.energy_scale_j, problem.track.sections
    pool = _Pool(problem, len(seeds))
    results: list[PlanResult] = [None] * len(seeds)  # type: ignore[list-item]
    errors: list[BaseException] = []

    def work(i: int, seed: int) -> None:
        def shared(p: PlanningProblem, b: int) -> Objective:
            return _SharedObjective(p, b, pool, i)
        try:
            results[i] = plan_with(problem, method, np.random.default_rng(seed), budget, None,
                                   shared, **options)
        except BaseException as exc:  # re-raised in the caller
            errors.append(exc)
        finally:
            pool.leave()

    threads = [threading.Thread(target=work, args=(i, s)) for i, s in enumerate(seeds)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return results
