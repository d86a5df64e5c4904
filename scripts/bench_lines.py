#!/usr/bin/env python3
"""Planning on every bundled line: regenerate the lines section of BENCHMARKS.md.

    .venv/bin/python scripts/bench_lines.py            # every section of every line (long)
    .venv/bin/python scripts/bench_lines.py --quick    # sections up to 300 cells, one seed
    .venv/bin/python scripts/bench_lines.py --quick --directions down   # one direction only
    .venv/bin/python scripts/bench_lines.py --tune     # the tuning set: settings of RR-ABC,
                                                       # ABC and GA (docs/PLANNING.md)

Every stop-to-stop section of every bundled line with its natural train, in both directions
("up" as the file stores the line, "down" the other way: `Line.reversed`, as the sweeps and
`journey --direction down` run it), at trip times of 1.05, 1.15 and 1.30 x the section's
minimum running time: the exact method (running time,
certified gap, CPU), RR-ABC, ABC and GA at the default budget (gap above the exact optimum at
max(T_D, T_R), so a late profile is compared with the optimum for the time it took). The
heuristics' settings were tuned on TUNING_SET only (up direction, other trip times, other
seeds); the table reports the tuning sections and the held-out sections (every other
section, and every section run down) in separate rows, per direction and over both. CPU is process time of
one solve alone (time.process_time), on a machine shared with other jobs.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from metro_ato.io import load_line, load_train  # noqa: E402
from metro_ato.model.dynamics import gradient_force_n  # noqa: E402
from metro_ato.planning import PlanningProblem, decoding, plan  # noqa: E402
from metro_ato.planning.batch import plan_many  # noqa: E402
from metro_ato.planning.optimal import GAP_TARGET, TIME_TOLERANCE_S, solve_optimal  # noqa: E402
from metro_ato.planning.polish import polish  # noqa: E402
from metro_ato.model.line import DIRECTIONS  # noqa: E402
from metro_ato.sweep.scenario import interval, section_label, stop_count  # noqa: E402
from benchmarks_md import write_section  # noqa: E402

# (line, train, speed limit): each bundled line with its natural train.
LINES = (
    ("ttobench:CN_Songjiazhuang_Yizhuang", "ttobench:CN_Beijing_Subway", "line"),
    ("ttobench:CH_Stadelhofen_Altstetten", "ttobench:CH_Stadler_FLIRT_TPF", "line"),
    ("ttobench:00_reference", "ttobench:CH_Stadler_FLIRT_TPF", "line"),
    ("ttobench:00_var_gradient_plus_10", "ttobench:CH_Stadler_FLIRT_TPF", "line"),
    ("ttobench:00_var_speed_limit_wind", "ttobench:CH_Stadler_FLIRT_TPF", "line"),
    ("qingdao", "qingdao", "safety"),
)
FACTORS = (1.05, 1.15, 1.30)
# The heuristics were tuned here only: other trip times (TUNING_FACTORS), other seeds.
TUNING_SET = (("qingdao", 0), ("ttobench:CN_Songjiazhuang_Yizhuang", 0),
              ("ttobench:CN_Songjiazhuang_Yizhuang", 2), ("ttobench:CN_Songjiazhuang_Yizhuang", 5),
              ("ttobench:CN_Songjiazhuang_Yizhuang", 9))
TUNING_FACTORS = (1.10, 1.20)
TUNING_SEEDS = (100, 101, 102, 103, 104)
SEEDS = (1, 2, 3)        # RR-ABC; the baselines run seed 1 (ABC's batches of 20 are slow)
HEURISTICS = ("rr-abc", "abc", "ga")
LONG_CELLS = 300        # above this, one seed per heuristic (and --quick skips the section)


def say(text: str = "") -> None:
    print(text, flush=True)


def short(name: str) -> str:
    return name.split(":")[-1]


def section_problem(line_name: str, train_name: str, limit: str, i: int,
                    factor: float, direction: str = "up") -> PlanningProblem:
    """Section `i` of the line run in `direction` (stops counted along the direction of
    travel) at `factor` x its minimum running time."""
    train = load_train(train_name)
    line = interval(line_name, i, i + 1, direction)
    fastest = PlanningProblem(train, line, 1e5, speed_limit=limit)
    t = round(factor * fastest.track.minimum_running_time_s, 1)
    return PlanningProblem(train, line, t, speed_limit=limit)


class Optima:
    """The exact optimum (no bound) at a running time >= T_D, cached per problem and 0.01 s:
    the optimum at T_D polished to the later time (it is feasible there)."""

    def __init__(self) -> None:
        self.cache: dict[tuple[int, float], float] = {}
        self.paths: dict[int, np.ndarray] = {}
        self.problems: dict[int, PlanningProblem] = {}  # kept alive: their ids stay unique

    def remember(self, problem: PlanningProblem, energy_j: float, e: np.ndarray) -> None:
        self.cache[(id(problem), problem.trip_time_s)] = energy_j
        self.paths[id(problem)] = e
        self.problems[id(problem)] = problem

    def energy_j(self, problem: PlanningProblem, time_s: float) -> float:
        t = max(problem.trip_time_s, round(time_s, 2))
        key = (id(problem), t)
        if key not in self.cache:
            if id(problem) not in self.paths:
                sol = solve_optimal(problem, certify=False)
                self.remember(problem, sol.energy_j, sol.e)
            if t > problem.trip_time_s:
                self.cache[key] = polish(problem, self.paths[id(problem)], t).energy_j
        return self.cache[key]


@dataclass
class Record:
    line: str
    method: str
    section: int              # along the direction of travel
    factor: float
    cells: int
    tuning: bool
    direction: str = "up"
    label: str = ""           # the section by the file's stop indices (section_label)
    time_error_s: list[float] = field(default_factory=list)   # T_D - T_R
    gap: list[float] = field(default_factory=list)            # exact: certified gap
    # heuristics: the gap to the exact optimum braking as they do (`same_braking`)
    same_braking_gap: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)


def run_exact(problem: PlanningProblem, rec: Record, optima: Optima) -> None:
    start = time.process_time()
    r = plan(problem, "optimal")
    rec.cpu_s.append(time.process_time() - start)
    rec.time_error_s.append(r.time_error_s)
    assert r.lower_bound_j is not None  # the optimal method certifies its plans
    rec.gap.append(r.energy_j / r.lower_bound_j - 1.0)
    if not r.success:
        rec.messages.append(r.message)
    optima.remember(problem, r.energy_j, 0.5 * r.profile.v_mps ** 2)


def same_braking(problem: PlanningProblem) -> PlanningProblem:
    """`problem` with the braking the heuristics' decoder uses (`braking_margin` of the
    envelope's share) as the envelope itself: its exact optimum is the best the heuristics
    could reach, and what it saves less than the full optimum is the margin's cost;
    `problem` itself when they brake with the whole envelope (its optimum is not solved
    twice)."""
    if problem.braking_margin == 1.0:
        return problem
    return replace(problem, braking_share=problem.braking_share * problem.braking_margin,
                   braking_margin=1.0)


def run_heuristic(problem: PlanningProblem, method: str, seeds: tuple[int, ...], rec: Record,
                  optima: Optima, braked: PlanningProblem) -> None:
    start = time.process_time()
    first = plan(problem, method, rng=np.random.default_rng(seeds[0]))
    rec.cpu_s.append(time.process_time() - start)
    runs = [first] + (plan_many(problem, method, list(seeds[1:])) if len(seeds) > 1 else [])
    for r in runs:
        rec.time_error_s.append(r.time_error_s)
        rec.gap.append(r.energy_j / optima.energy_j(problem, r.running_time_s) - 1.0)
        rec.same_braking_gap.append(r.energy_j / optima.energy_j(braked, r.running_time_s)
                                    - 1.0)
        if not r.success:
            rec.messages.append(r.message)


def benchmark(quick: bool, directions: tuple[str, ...] = DIRECTIONS) -> list[Record]:
    records: list[Record] = []
    optima = Optima()
    runs = [(line, direction) for line in LINES for direction in directions]
    for (line_name, train_name, limit), direction in runs:
        stops = stop_count(line_name, direction)
        for i in range(stops - 1):
            # tuned on the up direction only: every section run down is held out
            tuning = direction == "up" and (line_name, i) in TUNING_SET
            label = section_label(direction, i, stops)
            for factor in FACTORS:
                problem = section_problem(line_name, train_name, limit, i, factor, direction)
                cells = problem.track.n_cells
                if quick and cells > LONG_CELLS:
                    continue
                seeds = SEEDS[:1] if (quick or cells > LONG_CELLS) else SEEDS
                rec = Record(line_name, "optimal", i, factor, cells, tuning, direction, label)
                run_exact(problem, rec, optima)
                records.append(rec)
                say(f"{short(line_name)} {label} x{factor:.2f} ({cells} cells) optimal: "
                    f"T_err {rec.time_error_s[0]:+.3f} s, gap {100 * rec.gap[0]:.3f} %, "
                    f"{rec.cpu_s[0]:.2f} s CPU")
                braked = same_braking(problem)
                for method in HEURISTICS:
                    rec = Record(line_name, method, i, factor, cells, tuning, direction, label)
                    run_heuristic(problem, method, seeds if method == "rr-abc" else seeds[:1],
                                  rec, optima, braked)
                    records.append(rec)
                    say(f"    {method}: gaps " + " ".join(f"{100 * g:+.2f} %" for g in rec.gap)
                        + f", T_err " + " ".join(f"{t:+.2f}" for t in rec.time_error_s)
                        + f" s, {rec.cpu_s[0]:.2f} s CPU")
    return records


def _worst(records: list[Record], values) -> tuple[float, str]:
    """The largest of values(record) over the records, and where it occurred."""
    found = [(v, f"{r.label} x{r.factor:.2f}") for r in records for v in values(r)]
    return max(found, key=lambda item: item[0])


def _summary(line: str, method: str, direction: str, recs: list[Record]) -> list[str]:
    gaps = [g for r in recs for g in r.gap]
    errs = [abs(t) for r in recs for t in r.time_error_s]
    cpus = [c for r in recs for c in r.cpu_s]
    worst_gap, where_gap = _worst(recs, lambda r: r.gap)
    worst_err, where_err = _worst(recs, lambda r: [abs(t) for t in r.time_error_s])
    worst_cpu, where_cpu = _worst(recs, lambda r: r.cpu_s)
    exact = recs[0].method == "optimal"
    fails = str(sum(1 for r in recs if r.messages)) if exact else "-"
    braked = "-"
    if not exact:
        worst_braked, where_braked = _worst(recs, lambda r: r.same_braking_gap)
        braked = (f"{100 * worst_braked:+.2f} % ({where_braked}) / "
                  f"{100 * np.median([g for r in recs for g in r.same_braking_gap]):+.2f} %")
    return [short(line), method, direction, str(len({(r.line, r.direction, r.section) for r in recs})),
            str(len(gaps)), f"{worst_err:.3f} ({where_err}) / {np.median(errs):.3f}",
            f"{100 * worst_gap:+.2f} % ({where_gap}) / {100 * np.median(gaps):+.2f} %",
            f"{worst_cpu:.2f} ({where_cpu}) / {np.median(cpus):.2f}", fails, braked]


def summary_rows(records: list[Record]) -> list[list[str]]:
    """One row per line, method and direction, and one over both directions (heuristics:
    tuning and held-out sections apart; the down direction is held out throughout)."""
    groups: dict[tuple[str, str, bool], list[Record]] = {}
    for r in records:
        groups.setdefault((r.line, r.method, r.tuning and r.method != "optimal"), []).append(r)
    order = [name for name, _, _ in LINES]
    methods = ("optimal",) + HEURISTICS
    rows = []
    for (line, method, tuning), recs in sorted(
            groups.items(), key=lambda g: (order.index(g[0][0]), methods.index(g[0][1]),
                                           not g[0][2])):
        kind = "" if method == "optimal" else (" (tuning set)" if tuning else " (held out)")
        present = [d for d in DIRECTIONS if any(r.direction == d for r in recs)]
        for direction in present:
            rows.append(_summary(line, method + kind, direction,
                                 [r for r in recs if r.direction == direction]))
        if len(present) > 1:
            rows.append(_summary(line, method + kind, "both", recs))
    for method in methods:
        for tuning in (True, False):
            recs = [r for r in records if r.method == method
                    and (r.tuning and method != "optimal") == tuning]
            if not recs or (tuning and method == "optimal"):
                continue
            kind = "" if method == "optimal" else (" (tuning set)" if tuning else " (held out)")
            present = [d for d in DIRECTIONS if any(r.direction == d for r in recs)]
            for direction in present + (["both"] if len(present) > 1 else []):
                group = [r for r in recs if direction in ("both", r.direction)]
                row = _summary("all lines", method + kind, direction, group)
                row[0] = "**all lines**"
                rows.append(row)
    return rows


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


def accounting_rows() -> list[list[str]]:
    """The planner's energy against independent integrations of its own profile (Yizhuang,
    T = 1.15 x T_min): the Davis resistance at the speeds along each cell (v^2 linear in s),
    the gradient force at the cell start, at the cell midpoint, and its mean over the cell (the
    planner's model)."""
    rows = []
    line_name, train_name = LINES[0][:2]
    for i in range(len(load_line(line_name).stations) - 1):
        problem = section_problem(line_name, train_name, "line", i, 1.15)
        r = plan(problem, "optimal", certify=False)
        vehicle, line, p = problem.vehicle, problem.line, r.profile
        s, v = p.s_m, p.v_mps
        ds = np.diff(s)
        a = np.diff(v ** 2) / (2 * ds)
        frac = (np.arange(400) + 0.5) / 400
        speeds = np.sqrt(v[:-1, None] ** 2 + frac[None, :] * np.diff(v ** 2)[:, None])
        davis = vehicle.davis.force_n(speeds.ravel()).reshape(speeds.shape).mean(axis=1)
        base = vehicle.effective_mass_kg * a + davis
        pts = s[:-1, None] + frac[None, :] * ds[:, None]
        mean = gradient_force_n(vehicle, line, pts.ravel()).reshape(pts.shape).mean(axis=1)
        out = []
        for grade in (gradient_force_n(vehicle, line, s[:-1]),
                      gradient_force_n(vehicle, line, 0.5 * (s[:-1] + s[1:])), mean):
            out.append(float(np.sum(np.maximum(base + grade, 0.0) * ds)))
        rows.append([f"{i}->{i + 1}", f"{r.energy_j / 1e3:,.0f}"]
                    + [f"{e / 1e3:,.0f} ({100 * (e / r.energy_j - 1):+.2f} %)" for e in out])
    return rows


def report(records: list[Record], quick: bool, wall_s: float, cpu_s: float,
           directions: tuple[str, ...] = DIRECTIONS) -> str:
    date = datetime.date.today().isoformat()
    cmd = "scripts/bench_lines.py" + (" --quick" if quick else "")
    if tuple(directions) != DIRECTIONS:
        cmd += " --directions " + " ".join(directions)
    lines_txt = ", ".join(f"{short(a)} with {short(b)} ({c} limits)" for a, b, c in LINES)
    out = ["## Planning on every line", "",
           f"Generated by `.venv/bin/python {cmd}` on {date}. Every stop-to-stop section of "
           f"{lines_txt}, run {' and '.join(directions)} (up: the line as its file stores "
           f"it; down: the other way, `Line.reversed` as the sweeps and `journey --direction "
           f"down` run it, sections named by the file's stop indices); trip times "
           f"{', '.join(f'{f:.2f}' for f in FACTORS)} x the section's "
           f"minimum running time on the planning grid. Exact method: `plan(problem, "
           f"'optimal')` (DP, polish, certified bound). Heuristics at the default budget "
           f"(6000 evaluations), RR-ABC seeds {', '.join(map(str, SEEDS))}, ABC and GA seed 1 "
           f"(RR-ABC one seed on sections above {LONG_CELLS} cells); their gap is the energy above the exact optimum at max(T_D, "
           f"T_R). Their settings were tuned on the tuning set only (Qingdao and Yizhuang "
           f"0->1, 2->3, 5->6, 9->10 at 1.10 and 1.20 x T_min, seeds 100-104; "
           f"docs/PLANNING.md), all run up; the held-out rows are the other sections and every "
           f"section run down (nothing was tuned on the down direction). Rows per direction "
           f"and over both (\"both\"); \"all lines\" rows pool every line. CPU: process time "
           f"of one solve alone (seed 1 for the heuristics).", "",
           f"Targets on every section: exact |T_R - T_D| <= {TIME_TOLERANCE_S:g} s, certified "
           f"gap <= {100 * GAP_TARGET:g} %, <= 3 s CPU (goal 1 s); RR-ABC median <= 1 % and "
           f"worst <= 2 % above the optimum, <= 2 s CPU.", ""]
    out += table(["line", "method", "direction", "sections", "runs",
                  "abs(T_D - T_R) worst / median [s]",
                  "gap worst (where) / median", "CPU worst (where) / median [s]",
                  "exact: runs missing a target",
                  "gap to the optimum braking as the heuristics do"], summary_rows(records))
    misses = [(r, m) for r in records if r.method == "optimal" for m in r.messages]
    if misses:
        out += ["", "Exact solves that missed a target (their own message):", ""]
        out += [f"- {short(r.line)} {r.label} x{r.factor:.2f}: {m}"
                for r, m in misses]
    out += ["", "### Energy accounting (Yizhuang, T = 1.15 x T_min, the exact profile)", "",
            "The planner's energy against independent integrations of its own profile (its "
            "(s, v) samples, the file's gradients, Davis resistance R at the speeds along each cell, "
            "v^2 linear in s, traction = max(0, m(1+rho)a + mean R + G) per cell), with the gradient force G at the cell start, at the cell "
            "midpoint, and as its mean over the cell (the planner's model, docs/PLANNING.md).",
            ""]
    out += table(["section", "planner [kJ]", "G at cell start", "G at cell midpoint",
                  "G mean over the cell"], accounting_rows())
    load = os.getloadavg()[0]
    out += ["", f"Benchmark run time: {wall_s:.0f} s wall, {cpu_s:.0f} s CPU of this process "
            f"(load average {load:.1f} at the end, 2 cores shared with other jobs)."]
    return "\n".join(out)


# --------------------------------------------------------------------------- tuning
# The settings compared on the tuning set, as changes from the defaults (the defaults are the
# winners: lowest median gap, medians within 0.05 % decided by the mean gap; docs/PLANNING.md
# says where a tie was decided otherwise). "budget" is the evaluation budget (default
# 6000); "grade_split_mps2", "min_piece_m", "split_window" and "valley_j_per_kg" set the
# decoder's piece split (decoding.py, shared by the three methods; inf: no split, one piece
# per speed-limit section).
ENCODING_KEYS = ("grade_split_mps2", "min_piece_m", "no_cruise_braking", "split_window",
                 "valley_j_per_kg")
TUNE_GRID: dict[str, list[dict[str, Any]]] = {
    "rr-abc": [{}, {"split_window": 1}, {"valley_j_per_kg": 0.0}, {"valley_j_per_kg": 5.0},
               {"valley_j_per_kg": 10.0}, {"valley_j_per_kg": 40.0},
               {"no_cruise_braking": 0}, {"n_sources": 40},
               {"dims_per_move": 4}],
    "ga": [{}, {"population": 80}],
    "abc": [{}, {"n_sources": 80}],
}


@contextmanager
def encoding(change: dict):
    """The decoder's piece split set to the change's encoding keys for the block."""
    saved = {k: getattr(decoding, k.upper()) for k in ENCODING_KEYS}
    try:
        for k in ENCODING_KEYS:
            if k in change:
                setattr(decoding, k.upper(), type(saved[k])(change[k]))
        decoding.clear_cell_tables()   # the tracks' tables hold their encoding
        yield
    finally:
        for k, v in saved.items():
            setattr(decoding, k.upper(), v)
        decoding.clear_cell_tables()


def tune(methods: list[str]) -> None:
    """Median / worst / mean gap over the tuning set for each setting (changes from the
    current defaults) and the worst CPU of one solve alone (seed TUNING_SEEDS[0]), printed
    as markdown."""
    optima = Optima()
    problems, labels = [], []
    for line_name, i in TUNING_SET:
        train_name, limit = next((t, lim) for ln, t, lim in LINES if ln == line_name)
        problems += [section_problem(line_name, train_name, limit, i, f)
                     for f in TUNING_FACTORS]
        labels += [f"{short(line_name)} {i}->{i + 1} x{f:.2f}" for f in TUNING_FACTORS]
    for method in methods:
        say(f"#### {method} (changes from the defaults; {len(problems)} problems x "
            f"{len(TUNING_SEEDS)} seeds)")
        rows = []
        for change in TUNE_GRID[method]:
            options = {k: v for k, v in change.items() if k not in ENCODING_KEYS}
            gaps, cpus, where = [], [], []
            with encoding(change):
                for p, label in zip(problems, labels):
                    start = time.process_time()
                    plan(p, method, rng=np.random.default_rng(TUNING_SEEDS[0]), **options)
                    cpus.append(time.process_time() - start)
                    for seed, r in zip(TUNING_SEEDS,
                                       plan_many(p, method, list(TUNING_SEEDS), **options)):
                        gaps.append(r.energy_j / optima.energy_j(p, r.running_time_s) - 1.0)
                        where.append(f"{label} seed {seed}")
            g = 100 * np.array(gaps)
            rows.append([json.dumps(change) if change else "defaults", f"{np.median(g):.2f} %",
                         f"{np.max(g):.2f} % ({where[int(np.argmax(g))]})",
                         f"{np.percentile(g, 90):.2f} %",
                         f"{np.mean(g):.2f} %", f"{max(cpus):.2f} / {np.median(cpus):.2f}"])
            say(" | ".join(rows[-1]))
        say("\n".join(table(["setting", "median gap", "worst", "90th pct", "mean",
                              "CPU worst / median [s]"], rows)))
        say(f"(load average {os.getloadavg()[0]:.1f})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short sections, one seed")
    ap.add_argument("--tune", nargs="*", metavar="METHOD", help="tuning grids (default: all)")
    ap.add_argument("--directions", nargs="+", choices=DIRECTIONS, default=list(DIRECTIONS),
                    help="up: the line as stored, down: the other way (default: both)")
    args = ap.parse_args()
    directions = tuple(d for d in DIRECTIONS if d in args.directions)
    if args.tune is not None:
        tune(args.tune or list(HEURISTICS))
        return 0
    wall, cpu = time.time(), time.process_time()
    records = benchmark(args.quick, directions)
    text = report(records, args.quick, time.time() - wall, time.process_time() - cpu,
                  directions)
    say(text)
    write_section("lines", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
