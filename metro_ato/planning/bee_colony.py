"""Artificial bee colonies: Karaboga's standard ABC and the paper's RR-ABC (Sec. 4.3, Eq. 19-24).

One algorithm with the differences as parameters (`BeeColonySettings`):

* initialisation: uniform (ABC) or chaotic with mirror sources (RR-ABC, Eq. 19): per source
  ch_1 ~ U(0, 1), ch_{j+1} = sin(pi ch_j), x_ij = ch_j; its mirror (opposition) point
  1 - x_i is evaluated too and the better of each pair is kept.
* employed bees (Eq. 20): x'_iw = x_iw + R_iw (x_iw - x_kw) for W dimensions at once (ABC:
  W = 1), R ~ U(-1, 1), k != i.
* elite-group guidance (our definition; the paper names it only): a term
  psi_iw (x_ew - x_iw), psi ~ U(0, C), pulls every move towards x_e, a member of the elite group
  (the `elite_size` best sources) drawn at random per move. Drawing from a group rather than
  the single best (as gbest-guided ABC does) keeps the pull without collapsing the colony.
* onlookers (Eq. 23-24): roulette on fit = 1 / (1 + f) (Eq. 21); RR-ABC scales the step by the
  radius r_i = phi + cos(pi trial_i / (2 Limit)), wide for fresh sources, narrow for sources
  that keep failing.
* scouts: a source not improved for `limit` trials is replaced (by the initialiser).
* local refinement (our addition, RR-ABC only): the last `refine_share` of the budget goes
  to a time-compensated batch pattern search from the best source (`local_search.py`).
Every phase evaluates its candidates as one batch; greedy selection (Eq. 22) follows in order.
Decisions live in the unit cube; moves are clipped to it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from metro_ato.errors import require
from metro_ato.planning.local_search import pattern_search
from metro_ato.planning.search import Callback, Progress, SearchOutcome, outcome


@dataclass(frozen=True)
class BeeColonySettings:
    """Colony size, scout limit and the RR-ABC options (Sec. 4.2-4.3, Eq. 20-26)."""
    n_sources: int = 20             # SN: employed bees = onlookers = food sources
    limit: int = 30                 # trials before a scout replaces a source
    dims_per_move: int = 1          # W
    chaotic_mirror_init: bool = False
    onlooker_radius: bool = False   # Eq. 23-24
    radius_offset: float = 0.1      # phi
    elite_size: int = 0             # 0: no elite guidance
    elite_pull: float = 1.5         # C
    max_scouts: int = 1             # scouts per cycle (Karaboga: one)
    refine_share: float = 0.0       # share of the budget for the final pattern search
    refine_step: float = 0.05       # its initial step per dimension
    refine_starts: int = 1          # sources refined briefly before the final refinement
    refine_jumps: bool = True       # structural moves of the coast genes in the refinement

    def __post_init__(self) -> None:
        owner = "BeeColonySettings"
        require(self.n_sources >= 2, "n_sources", self.n_sources, "an integer >= 2", owner)
        require(self.limit >= 1, "limit", self.limit, "an integer >= 1", owner)
        require(self.dims_per_move >= 1, "dims_per_move", self.dims_per_move, ">= 1", owner)
        require(0 <= self.elite_size <= self.n_sources, "elite_size", self.elite_size,
                "0..n_sources", owner)
        require(math.isfinite(self.radius_offset) and self.radius_offset >= 0, "radius_offset",
                self.radius_offset, "a number >= 0", owner)
        require(self.max_scouts >= 1, "max_scouts", self.max_scouts, ">= 1", owner)
        require(0.0 <= self.refine_share < 1.0, "refine_share", self.refine_share,
                "a share of the budget in [0, 1)", owner)
        require(0.0 < self.refine_step <= 0.5, "refine_step", self.refine_step,
                "a step in (0, 0.5]", owner)
        require(1 <= self.refine_starts <= self.n_sources, "refine_starts", self.refine_starts,
                "1..n_sources", owner)


ABC_SETTINGS = BeeColonySettings(n_sources=20, limit=60)
RR_ABC_SETTINGS = BeeColonySettings(n_sources=80, limit=60, dims_per_move=6,
                                    chaotic_mirror_init=True, onlooker_radius=True,
                                    elite_size=4, refine_share=0.15, refine_step=0.1)


def _chaotic(rng: np.random.Generator, count: int, dim: int) -> np.ndarray:
    ch = np.empty((count, dim))
    ch[:, 0] = rng.uniform(0.0, 1.0, count)
    for j in range(1, dim):
        ch[:, j] = np.sin(np.pi * ch[:, j - 1])
    return ch


class _Colony:
    def __init__(self, objective, settings: BeeColonySettings, rng: np.random.Generator,
                 progress: Progress) -> None:
        self.f_obj, self.cfg, self.rng, self.progress = objective, settings, rng, progress
        self.dim = objective.dim

    def new_sources(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        if not self.cfg.chaotic_mirror_init:
            x = self.rng.uniform(0.0, 1.0, (count, self.dim))
            return x, self.evaluate(x)
        x = _chaotic(self.rng, count, self.dim)
        both = np.vstack([x, 1.0 - x])
        f = self.evaluate(both)
        keep = f[count:] < f[:count]
        x = np.where(keep[:, None], both[count:], x)
        return x, np.where(keep, f[count:], f[:count])

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        f = self.f_obj(x)
        self.progress.offer(x, f)
        return f

    def moves(self, x: np.ndarray, f: np.ndarray, who: np.ndarray, trials: np.ndarray):
        """Candidates for the sources `who` (Eq. 20, 23-24, elite guidance)."""
        cfg, rng, n = self.cfg, self.rng, len(who)
        sn = x.shape[0]
        partner = (who + rng.integers(1, sn, n)) % sn  # uniform over k != i
        w = min(cfg.dims_per_move, self.dim)
        dims = np.argsort(rng.random((n, self.dim)), axis=1)[:, :w]
        mask = np.zeros((n, self.dim), dtype=bool)
        np.put_along_axis(mask, dims, True, axis=1)
        step = rng.uniform(-1.0, 1.0, (n, self.dim)) * (x[who] - x[partner])
        if cfg.onlooker_radius and trials is not None:
            radius = cfg.radius_offset + np.cos(np.pi * np.minimum(trials[who], cfg.limit)
                                                / (2.0 * cfg.limit))
            step *= radius[:, None]
        if cfg.elite_size:
            elite = np.argsort(f)[:cfg.elite_size]
            guide = x[elite[rng.integers(0, cfg.elite_size, n)]]
            step += rng.uniform(0.0, cfg.elite_pull, (n, self.dim)) * (guide - x[who])
        return np.clip(np.where(mask, x[who] + step, x[who]), 0.0, 1.0)


def bee_colony(objective, rng: np.random.Generator, settings: BeeColonySettings,
               callback: Callback = None) -> SearchOutcome:
    """Minimise `objective` (unit cube, batch evaluation) within its evaluation budget."""
    progress = Progress(callback)
    colony = _Colony(objective, settings, rng, progress)
    sn = settings.n_sources
    x, f = colony.new_sources(sn)
    trials = np.zeros(sn, dtype=np.int64)
    reserve = int(settings.refine_share * objective.budget)
    colony_budget = objective.budget - reserve
    while objective.nfev < colony_budget:
        # Employed bees: one move per source.
        left = colony_budget - objective.nfev
        who = np.arange(min(sn, left))
        cand = colony.moves(x, f, who, None)
        _greedy(x, f, trials, who, cand, colony.evaluate(cand))
        left = colony_budget - objective.nfev
        if left <= 0:
            progress.end_iteration(objective.nfev)
            break
        # Onlookers: roulette on fit = 1 / (1 + f) (Eq. 21).
        fit = 1.0 / (1.0 + np.maximum(f, 0.0))
        count = min(sn, left)
        who = rng.choice(sn, size=count, p=fit / fit.sum())
        cand = colony.moves(x, f, who, trials if settings.onlooker_radius else None)
        _greedy(x, f, trials, who, cand, colony.evaluate(cand))
        # Scouts.
        tired = np.flatnonzero(trials > settings.limit)
        left = colony_budget - objective.nfev
        if tired.size and left > 0:
            tired = tired[np.argsort(-trials[tired])][:settings.max_scouts]
            per_source = 2 if settings.chaotic_mirror_init else 1
            tired = tired[:max(left // per_source, 0)]
            if tired.size:
                x[tired], f[tired] = colony.new_sources(tired.size)
                trials[tired] = 0
        if progress.end_iteration(objective.nfev):
            break
    jumps = getattr(objective, "structural_genes", None)
    jumps = jumps() if (jumps is not None and settings.refine_jumps) else None
    if objective.remaining > 0 and not progress.stopped_by_callback:
        # Short refinements of the best few sources, then the rest on the best result.
        starts = np.argsort(f)[:settings.refine_starts]
        if len(starts) > 1:
            trial = objective.remaining // (2 * len(starts))
            found = [pattern_search(objective, progress, x[i], f[i], trial,
                                    settings.refine_step, jumps) for i in starts]
            j = int(np.argmin([fj for _, fj in found]))
            x0, f0 = found[j]
            step = settings.refine_step / 2
        else:
            x0, f0, step = progress.best_x, progress.best_f, settings.refine_step
        pattern_search(objective, progress, x0, f0, objective.remaining, step, jumps)
    return outcome(progress, objective.nfev, objective.budget)


def _greedy(x, f, trials, who, cand, f_cand) -> None:
    """Eq. 22, applied in order (several onlookers may work on one source)."""
    for j, i in enumerate(who):
        if f_cand[j] < f[i]:
            x[i], f[i], trials[i] = cand[j], f_cand[j], 0
        else:
            trials[i] += 1
