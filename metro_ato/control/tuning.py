"""The tuning procedure every controller goes through (docs/CONTROL.md, "Tuning procedure").

Random search (log-uniform where a gain spans decades) over a controller's gains, then a
local (1+1) refinement around the best, each candidate scored on *training* scenarios: the
sections of `TRAINING_SECTIONS` (every bundled train, a few sections of each of its short
lines and one steep descent), planned as the node graph plans them for `TRAINING_FACTORS`
times their minimum running time, tracked at the `TUNING_CASES` delay pairs (one with speed
noise). None of them is an evaluation case: scripts/bench_lines_tracking.py evaluates on the
other sections and directions (the held-out set), at other trip-time factors and other delay
pairs, and reports the training sections apart; Tables 8-9 (scripts/bench_tracking.py) use
other trip times and pairs. The score is the mean over scenarios of the five indices of
Table 9, each divided by its target,

    score = |T_err|/0.5 s + E_excess/1 % + jerk/0.04 m/s^3 + e_v/0.05 m/s + |stop|/0.1 m

plus 100 for a trip that does not end at standstill and 10 per ATP intervention. The same
budget, seed and scenarios are used for all four controllers. The result becomes the
registry's defaults (`metro_ato.control.registry.TUNED`); `scripts/tune_controllers.py`
reruns it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from metro_ato.control.closed_loop import TrackingResult, run_closed_loop
from metro_ato.control.registry import make_controller, to_overrides
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.plant.train_plant import PlantParams, TrainPlant
from metro_ato.profile import SpeedProfile
from metro_ato.safety.limits import SafetyLimits, compute_safety_limits

# (T_d, tau, speed noise std): none of the evaluation pairs; one noisy case so that a gain
# set that amplifies measurement noise (chattering, jerk) loses.
TUNING_CASES = ((0.6, 0.15, 0.0), (1.1, 0.35, 0.01))
TUNING_PAIRS = tuple((d, tau) for d, tau, _ in TUNING_CASES)
# line name -> the sections the tuning runs on, as (direction, section counted along it):
# every train, short lines only, and for each train one sustained steep descent (at least
# 500 m steeper than -15 per mille), where a plan coasts downhill on little energy. The
# descents are run down, so that every up section outside this set stays held out.
TRAINING_SECTIONS: dict[str, tuple[tuple[str, int], ...]] = {
    "qingdao": (("up", 0), ("down", 0)),
    "ttobench:CN_Songjiazhuang_Yizhuang": (("up", 1), ("up", 5), ("up", 8), ("up", 11),
                                           ("down", 2)),
    "ttobench:CH_Stadelhofen_Altstetten": (("up", 1), ("down", 1)),
}
TRAINING_TRAINS = {"qingdao": "qingdao",
                   "ttobench:CN_Songjiazhuang_Yizhuang": "ttobench:CN_Beijing_Subway",
                   "ttobench:CH_Stadelhofen_Altstetten": "ttobench:CH_Stadler_FLIRT_TPF"}
TRAINING_FACTORS = (1.10, 1.22)  # x the minimum running time (evaluation: 1.05, 1.15, 1.30)


def is_training(line_name: str, direction: str, section: int) -> bool:
    """Whether the tuning runs on this section (`section` counted along `direction`)."""
    return (direction, section) in TRAINING_SECTIONS.get(line_name, ())


# name -> {parameter: (low, high, "log" | "lin") or a tuple of choices}
_COAST = {"coast_dead_zone_mps2": (-0.01, 0.4, "lin")}  # < 0: no coasting logic
SEARCH_SPACES: dict[str, dict[str, tuple]] = {
    "pid": {"kp_per_s": (0.1, 4.0, "log"), "ki_per_s2": (0.002, 1.0, "log"),
            "kd": (0.0, 1.0, "lin"), "kx_per_s2": (0.005, 1.0, "log"),
            "preview_factor": (0.0, 1.5, "lin"), **_COAST},
    "stsmc": {"beta_per_s": (0.01, 2.0, "log"), "switching_gain_mps2": (0.05, 1.0, "log"),
              "boundary_layer": (0.02, 1.0, "log"), "pq": ((7, 5), (5, 3), (9, 7), (11, 7)),
              "power_band_mps": (0.005, 0.2, "log"), **_COAST},
}
SEARCH_SPACES["atsmc"] = dict(SEARCH_SPACES["stsmc"], a_rate=(0.002, 2.0, "log"))
SEARCH_SPACES["atsmc-dob"] = dict(SEARCH_SPACES["atsmc"], dob_filter_s=(0.1, 1.5, "log"),
                                 shape_lag=(True, False), follow_line=(False, True))


@dataclass(frozen=True)
class TuningScenario:
    """One training section with its planned reference (and its limits, computed once)."""

    vehicle: Vehicle
    line: Line
    profile: SpeedProfile
    limits: SafetyLimits
    label: str = ""


def scenario(vehicle: Vehicle, line: Line, profile: SpeedProfile,
             label: str = "") -> TuningScenario:
    """A tuning scenario of a train, line and reference profile with its safety limits."""
    return TuningScenario(vehicle, line, profile, compute_safety_limits(vehicle, line), label)


def score(result: TrackingResult) -> float:
    """Sum of the Table 9 indices over their targets (lower is better)."""
    k = result.kpis
    value = (abs(k.arrival_time_error_s) / 0.5 + max(result.energy_excess_pct, 0.0) / 1.0
             + k.avg_jerk_mps3 / 0.04 + k.avg_speed_error_mps / 0.05
             + abs(k.stop_error_m) / 0.1)
    return value + (0.0 if result.stopped else 100.0) + 10.0 * len(result.atp_events)


def _is_choice(spec: tuple) -> bool:
    """A search dimension of choices, not a (low, high, scale) range."""
    return not (len(spec) == 3 and spec[2] in ("log", "lin"))


def _draw(space: dict[str, tuple], rng: np.random.Generator) -> dict[str, Any]:
    sample: dict[str, Any] = {}
    for key, spec in space.items():
        if _is_choice(spec):
            sample[key] = spec[int(rng.integers(len(spec)))]
        elif spec[2] == "log":
            sample[key] = float(math.exp(rng.uniform(math.log(spec[0]), math.log(spec[1]))))
        else:
            sample[key] = float(rng.uniform(spec[0], spec[1]))
    return sample


@dataclass(frozen=True)
class TuningResult:
    """The best gains found for one controller, their score and the evaluations spent."""
    name: str
    best: dict[str, Any]
    best_score: float
    evaluations: int


def evaluate(name: str, sample: dict[str, Any], scenarios: Sequence[TuningScenario],
             cases: Sequence[tuple[float, float, float]] = TUNING_CASES) -> float:
    """The mean score of `sample` over every scenario and case."""
    scores = []
    for sc in scenarios:
        for delay_s, lag_s, noise in cases:
            plant = TrainPlant(sc.vehicle, sc.line,
                               PlantParams(delay_s=delay_s, lag_s=lag_s,
                                           speed_noise_std_mps=noise),
                               np.random.default_rng(99), limits=sc.limits)
            ctrl = make_controller(name, delay_s, lag_s, envelope=plant.nominal_tables,
                                   **to_overrides(name, sample, delay_s, lag_s))
            scores.append(score(run_closed_loop(sc.profile, ctrl, plant)))
    return float(np.mean(scores))


def _perturb(space: dict[str, tuple], sample: dict[str, Any], sigma: float,
             rng: np.random.Generator) -> dict[str, Any]:
    """A neighbour of `sample`: log-normal steps for gains, a changed choice now and then."""
    out = dict(sample)
    for key, spec in space.items():
        if _is_choice(spec):
            if rng.random() < 0.15:
                out[key] = spec[int(rng.integers(len(spec)))]
            continue
        lo, hi, kind = spec
        if kind == "log":
            value = out[key] * math.exp(sigma * rng.normal())
        else:
            value = out[key] + sigma * (hi - lo) * 0.5 * rng.normal()
        out[key] = float(min(max(value, lo), hi))
    return out


def tune(name: str, scenarios: Sequence[TuningScenario], rng: np.random.Generator,
         budget: int = 80, refine: int = 40,
         cases: Sequence[tuple[float, float, float]] = TUNING_CASES,
         start: dict[str, Any] | None = None,
         progress: Callable[[int, float], None] | None = None) -> TuningResult:
    """Random search of `budget` candidates (log-uniform; `start`, e.g. the current
    defaults, is the first), then `refine` steps of a (1+1) local search around the best
    (log-normal steps, halved after 8 failures in a row)."""
    space = SEARCH_SPACES[name]
    best: dict[str, Any] = {}
    best_score = math.inf
    for i in range(budget):
        sample = dict(start) if (i == 0 and start) else _draw(space, rng)
        try:
            value = evaluate(name, sample, scenarios, cases)
        except ValueError:  # an invalid combination (rejected by the parameter checks)
            continue
        if value < best_score:
            best, best_score = sample, value
        if progress is not None:
            progress(i, best_score)
    sigma, fails = 0.4, 0
    for i in range(refine):
        sample = _perturb(space, best, sigma, rng)
        try:
            value = evaluate(name, sample, scenarios, cases)
        except ValueError:
            continue
        if value < best_score:
            best, best_score, fails = sample, value, 0
        else:
            fails += 1
            if fails >= 8:
                sigma, fails = sigma / 2.0, 0
        if progress is not None:
            progress(budget + i, best_score)
    return TuningResult(name, best, best_score, budget + refine)
