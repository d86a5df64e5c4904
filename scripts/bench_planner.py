#!/usr/bin/env python3
"""Planner benchmarks: regenerate the planner section of BENCHMARKS.md.

    .venv/bin/python scripts/bench_planner.py            # full run (a few minutes)
    .venv/bin/python scripts/bench_planner.py --quick    # 3 seeds instead of 10
    .venv/bin/python scripts/bench_planner.py --tune     # the baseline tuning grid (T = 150 s)
    .venv/bin/python scripts/bench_planner.py --tune-refinement   # RR-ABC's refinement (round 3)

Writes BENCHMARKS.md between <!-- planner:begin --> and <!-- planner:end -->, and the figures
under docs/figures/; prints every figure it writes.
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from metro_ato.errors import InfeasibleError  # noqa: E402
from metro_ato.io import load_interval, load_train  # noqa: E402
from metro_ato.planning import PlanningProblem, plan  # noqa: E402
from metro_ato.planning.api import DEFAULT_BUDGET  # noqa: E402
from metro_ato.planning.batch import plan_many  # noqa: E402
from metro_ato.planning.bee_colony import RR_ABC_SETTINGS  # noqa: E402
from metro_ato.sim import minimum_running_time_s  # noqa: E402
from metro_ato.safety import compute_safety_limits  # noqa: E402
from benchmarks_md import write_section  # noqa: E402

MS_EETC_KJ = 13175.0
HEURISTICS = ("rr-abc", "abc", "ga")


def qingdao(trip_time_s: float, **kw) -> PlanningProblem:
    return PlanningProblem(load_train(), load_interval(), trip_time_s, **kw)


def ttobench_problem() -> PlanningProblem:
    train = load_train("ttobench:CH_Stadler_FLIRT_TPF",
                       regenerative_braking=False)
    line = load_interval("ttobench:CH_Stadelhofen_Altstetten", 0, 1)
    return PlanningProblem(train, line, 107.6, speed_limit="line", start_speed_mps=0.1,
                           end_speed_mps=0.1)


def say(text: str = "") -> None:
    print(text, flush=True)


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


# --------------------------------------------------------------------------- tuning
def tune(seeds: int, budget: int) -> None:
    """Median final fitness at T = 150 s (a trip time not used for evaluation), seeds 100+.

    Round one: grids from the settings before tuning; round two (8 seeds): one change at a
    time around round one's winners and at the grids' edges. Every run spells out its full
    base, so the printout does not depend on the current defaults."""
    problem = qingdao(150.0)
    before = {
        "rr-abc": dict(n_sources=20, limit=30, dims_per_move=3, chaotic_mirror_init=True,
                       onlooker_radius=True, radius_offset=0.1, elite_size=4, elite_pull=1.5,
                       max_scouts=1),
        "abc": dict(n_sources=20, limit=30, dims_per_move=1, chaotic_mirror_init=False,
                    onlooker_radius=False, elite_size=0, max_scouts=1),
        "ga": dict(population=40, crossover_prob=0.9, eta_crossover=15.0, eta_mutation=20.0,
                   mutation_rate=1.0, elites=2),
    }
    grids = {
        "rr-abc": {"n_sources": [20, 40], "dims_per_move": [2, 3, 4], "elite_size": [0, 4]},
        "abc": {"n_sources": [10, 20, 40], "limit": [15, 30, 60]},
        "ga": {"population": [20, 40, 80], "eta_mutation": [5.0, 20.0],
               "mutation_rate": [1.0, 2.0]},
    }

    def score(method, options, count):
        funs = [plan(problem, method, rng=np.random.default_rng(100 + s), budget=budget,
                     **options).fun / 1e6 for s in range(count)]
        return f"{np.median(funs):.2f} | {max(funs):.2f}"

    for method, grid in grids.items():
        say(f"\n#### round one: {method} (base {before[method]})")
        say("| " + " | ".join(grid) + " | median fitness [MJ] | worst [MJ] |")
        say("|" + "---|" * (len(grid) + 2))
        for combo in itertools.product(*grid.values()):
            options = {**before[method], **dict(zip(grid, combo))}
            say("| " + " | ".join(str(v) for v in combo) + f" | {score(method, options, seeds)} |")
    winners = {
        "rr-abc": {**before["rr-abc"], "n_sources": 40, "dims_per_move": 4},
        "ga": {**before["ga"], "population": 20, "eta_mutation": 5.0, "mutation_rate": 2.0},
        "abc": {**before["abc"], "n_sources": 10, "limit": 60},
    }
    changes = {
        "rr-abc": [{}, {"limit": 15}, {"limit": 60}, {"max_scouts": 3}, {"elite_size": 8},
                   {"radius_offset": 0.3}, {"elite_pull": 1.0}],
        "ga": [{}, {"mutation_rate": 3.0}, {"mutation_rate": 4.0}, {"mutation_rate": 5.0},
               {"mutation_rate": 6.0}, {"eta_mutation": 2.0}, {"population": 30},
               {"eta_crossover": 5.0}],
        "abc": [{}, {"limit": 100}, {"n_sources": 5}],
    }
    say("\n#### round two (8 seeds)")
    say("| method | setting changed | median fitness [MJ] | worst [MJ] |")
    say("|---|---|---|---|")
    for method, variants in changes.items():
        for change in variants:
            options = {**winners[method], **change}
            say(f"| {method} | {change or winners[method]} | {score(method, options, 8)} |")


def tune_refinement(budget: int) -> None:
    """Round three (RR-ABC's local refinement), T = 150 s, seeds 100-109, final code: the
    share of the budget given to the pattern search, its first step, and its structural
    moves (refine_jumps). Median / worst final fitness and worst gap to the optimum."""
    problem = qingdao(150.0)
    opt = plan(problem, "optimal", certify=False).energy_j
    base = dataclasses.asdict(RR_ABC_SETTINGS)
    variants = [{"refine_share": 0.0}, {"refine_share": 0.2, "refine_step": 0.05},
                {"refine_share": 0.3, "refine_step": 0.05}, {"refine_share": 0.3},
                {"refine_share": 0.3, "refine_step": 0.2}, {"refine_share": 0.4},
                {"refine_share": 0.5}, {"refine_jumps": False}]
    say("| refinement (changed from the default) | median fitness [MJ] | worst [MJ] | "
        "median gap | worst gap |")
    say("|---|---|---|---|---|")
    for change in variants:
        runs = plan_many(problem, "rr-abc", list(range(100, 110)), budget, **{**base, **change})
        funs = [r.fun / 1e6 for r in runs]
        gaps = [100 * (r.energy_j / opt - 1) for r in runs]
        say(f"| {change} | {np.median(funs):.3f} | {max(funs):.3f} | {np.median(gaps):+.2f} % "
            f"| {max(gaps):+.2f} % |")


# --------------------------------------------------------------------------- benchmark
def curve_on(history, grid):
    """Best-so-far fitness at each evaluation count of `grid` (step function)."""
    nfev = np.array([h[0] for h in history])
    best = np.array([h[1] for h in history])
    idx = np.searchsorted(nfev, grid, side="right") - 1
    return np.where(idx >= 0, best[np.maximum(idx, 0)], np.nan)


@functools.lru_cache(maxsize=None)
def _optimum_at(trip_time_s: float) -> float:
    # No certified bound: only the energy is used.
    return plan(qingdao(trip_time_s), "optimal", certify=False).energy_j


def equal_time_gap(result) -> float:
    """Energy above the optimum planned for the heuristic's own running time [%] (a late
    arrival saves energy, so the gap at T_D alone would flatter it)."""
    return 100 * (result.energy_j / _optimum_at(round(result.running_time_s, 2)) - 1)


def run_seeds(problem, seeds, budget):
    """Every heuristic over seeds 1..seeds; the seeds of one method share their fitness
    batches (`plan_many`: same results as one `plan` per seed, shared wall time)."""
    return {m: plan_many(problem, m, list(range(1, seeds + 1)), budget) for m in HEURISTICS}


def single_walls(problem, budget, seeds_by_method):
    """Wall time of runs alone (plan, not plan_many), per method: the run-time figures."""
    return {m: [plan(problem, m, rng=np.random.default_rng(s), budget=budget).wall_time_s
                for s in seeds] for m, seeds in seeds_by_method.items()}


def convergence_figure(runs, optimum_j, budget, path):
    from metro_ato.viz.figures import new_figure, save
    fig, (ax,) = new_figure(1, 4.5)
    first = max(r.history[0][0] for results in runs.values() for r in results)
    grid = np.linspace(first, budget, 200)
    colours = {"rr-abc": "tab:red", "abc": "tab:blue", "ga": "tab:green"}
    for method, results in runs.items():
        curves = np.array([curve_on(r.history, grid) for r in results]) / 1e6
        med = np.nanmedian(curves, axis=0)
        lo, hi = np.nanpercentile(curves, 25, axis=0), np.nanpercentile(curves, 75, axis=0)
        ax.plot(grid, med, color=colours[method], label=f"{method} (median of {len(results)})")
        ax.fill_between(grid, lo, hi, color=colours[method], alpha=0.15)
    ax.axhline(optimum_j / 1e6, color="k", ls="--", lw=1, label="exact optimum (energy)")
    ax.set_ylim(optimum_j / 1e6 * 0.99, optimum_j / 1e6 * 1.12)
    ax.set_xlabel("fitness evaluations")
    ax.set_ylabel("best fitness (Eq. 18) [MJ]")
    ax.set_title("Fig. 14: convergence at T = 147 s, equal budget (band: quartiles)")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, str(path))


def profiles_figure(problem, results, path):
    from metro_ato.viz.figures import new_figure, save
    fig, (ax, axe) = new_figure(2, 3.6)
    limits = problem.track.limits
    ax.plot(limits.fixed.s_m, limits.fixed.v_mps * 3.6, "k-", lw=1.3, label="fixed limit")
    ax.plot(limits.safety.s_m, limits.safety.v_mps * 3.6, "b--", lw=1.0, label="safety limit")
    for r in results:
        p = r.profile
        ax.plot(p.s_m, p.v_mps * 3.6, lw=1.3,
                label=f"{r.method}: {r.energy_j / 1e3:,.0f} kJ, {r.running_time_s:.1f} s")
        work = np.concatenate([[0.0], np.cumsum(r.traction_n[:-1] * np.diff(p.s_m))])
        axe.plot(p.s_m, work / 1e3, lw=1.2, label=r.method)
    ax.set_ylabel("speed [km/h]")
    ax.set_title(f"Planned profiles, T = {problem.trip_time_s:g} s")
    ax.legend(fontsize=8, loc="lower center")
    axe.set_ylabel("cumulative traction energy [kJ]")
    axe.set_xlabel("distance [m]")
    for a in (ax, axe):
        a.grid(alpha=0.3)
    save(fig, str(path))


def benchmark(seeds: int, budget: int, out: Path, figures: Path) -> None:
    started = time.perf_counter()
    md: list[str] = ["## Planner (paper Sec. 6.1-6.3, Tables 6-7)", "",
                     f"Generated by `.venv/bin/python scripts/bench_planner.py"
                     f"{' --quick' if seeds < 10 else ''}"
                     f"{f' --budget {budget}' if budget != DEFAULT_BUDGET else ''}` on "
                     f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
                     f" ({seeds} seeds, budget {budget} evaluations per heuristic run). Energy is"
                     " the traction work at the wheel (Eq. 11-13); all runs on the 10 m grid of"
                     " `PlanningProblem`, one core, wall times include the decoding.", ""]
    vehicle, line = load_train(), load_interval()
    limits = compute_safety_limits(vehicle, line)
    t_min_safety = minimum_running_time_s(vehicle, line, limits.safety)
    t_min_line = minimum_running_time_s(vehicle, line)
    grid_min = qingdao(147.0).track.minimum_running_time_s
    md += [f"Minimum running time: {t_min_safety:.2f} s under the safety limit "
           f"({grid_min:.2f} s on the planning grid), {t_min_line:.2f} s under the line limits.",
           ""]
    say(md[-2])

    # Table 6 -------------------------------------------------------------------------
    rows = []
    optimum = {}
    try:
        qingdao(141.0).check_trip_time()
    except InfeasibleError as exc:
        rows.append(["141", "infeasible", "-", "-", "-", "-", "-", "-"])
        infeasible_note = str(exc)
    say("T = 141 s: " + infeasible_note)
    fastest = qingdao(147.0).track
    v_fast = np.sqrt(2 * fastest.ceiling_e)
    e_fast = fastest.energy_scale_j
    rows.append([f"{grid_min:.2f} (min)", "fastest profile", f"{grid_min:.2f}",
                 f"{e_fast / 1e3:,.0f}", "-", "-", "-", "-"])
    for t in (145.0, 147.0, 153.0):
        problem = qingdao(t)
        opt = plan(problem, "optimal")
        rr = plan(problem, "rr-abc", rng=np.random.default_rng(1))
        optimum[t] = opt
        for r in (rr, opt):
            gap = 100 * (r.energy_j / opt.energy_j - 1)
            shown = (f"{gap:+.2f} %" if r is rr else
                     f"bound {opt.lower_bound_j / 1e3:,.0f} kJ "
                     f"({100 * (opt.energy_j / opt.lower_bound_j - 1):+.3f} %)")
            same = f"{equal_time_gap(r):+.2f} %" if r is rr else "-"
            rows.append([f"{t:g}", r.method, f"{r.running_time_s:.2f}", f"{r.energy_j / 1e3:,.0f}",
                         f"{r.avg_jerk_mps3:.3f}", f"{r.time_error_s:+.2f}", shown, same,
                         f"{r.wall_time_s:.2f}"])
            say(f"Table 6  T={t:g} {r.method}: {r.energy_j / 1e3:,.0f} kJ, {r.running_time_s:.2f} s,"
                f" gap {gap:+.2f} %, {r.wall_time_s:.2f} s wall")
    md += ["### Table 6: trip times", "",
           f"T = 141 s cannot be run: `{infeasible_note}`. In its place: the minimum-time "
           "row (the fastest profile on the grid, which has no freedom left) and T = 145 s.", ""]
    md += table(["T_D [s]", "method", "T_R [s]", "energy [kJ]", "avg jerk [m/s^3]",
                 "T_error [s]", "gap to optimum (optimal: certified bound)",
                 "gap at its own T_R", "wall [s]"], rows)
    opt_e = {t: o.energy_j for t, o in optimum.items()}
    falls = all(opt_e[a] > opt_e[b] for a, b in zip(sorted(opt_e), sorted(opt_e)[1:]))
    md += ["", f"Energy falls as the trip time grows (optimum): "
           f"{' > '.join(f'{opt_e[t] / 1e3:,.0f}' for t in sorted(opt_e))} kJ: "
           f"{'yes' if falls else 'NO'}.",
           f"Exact solver at 147 s: {optimum[147.0].message}.",
           "Certified gap (profile - bound) / bound: " + ", ".join(
               f"{t:g} s: {100 * (o.energy_j / o.lower_bound_j - 1):.3f} % "
               f"(DP + bound {o.wall_time_s:.2f} s)" for t, o in sorted(optimum.items()))
           + "; target <= 1 %. The bound is a linear relaxation of the grid model that every "
           "profile meeting T_D satisfies (docs/PLANNING.md).", ""]

    # Table 7 -------------------------------------------------------------------------
    p147 = qingdao(147.0)
    cruise = plan(p147, "cruise")
    coast_runs = run_seeds(p147, seeds, budget)
    rr147 = coast_runs["rr-abc"]
    rr_med = float(np.median([r.energy_j for r in rr147]))
    save_rr = 100 * (1 - rr_med / cruise.energy_j)
    save_opt = 100 * (1 - optimum[147.0].energy_j / cruise.energy_j)
    md += ["### Table 7: coast mode versus cruising mode at 147 s", ""]
    md += table(["profile", "T_R [s]", "energy [kJ]", "avg jerk [m/s^3]", "saving vs cruising"], [
        ["cruising mode (uniform cruise speed, no coast)", f"{cruise.running_time_s:.2f}",
         f"{cruise.energy_j / 1e3:,.0f}", f"{cruise.avg_jerk_mps3:.3f}", "-"],
        [f"coast mode, RR-ABC (median of {seeds} seeds)",
         f"{np.median([r.running_time_s for r in rr147]):.2f}", f"{rr_med / 1e3:,.0f}",
         f"{np.median([r.avg_jerk_mps3 for r in rr147]):.3f}", f"{save_rr:.2f} %"],
        ["exact optimum", f"{optimum[147.0].running_time_s:.2f}",
         f"{optimum[147.0].energy_j / 1e3:,.0f}", f"{optimum[147.0].avg_jerk_mps3:.3f}",
         f"{save_opt:.2f} %"]])
    md += ["", f"The paper reports a 9.55 % saving of coast over cruising mode.", ""]
    say(f"Table 7: cruise {cruise.energy_j / 1e3:,.0f} kJ, RR-ABC {rr_med / 1e3:,.0f} kJ "
        f"(saving {save_rr:.2f} %), optimum saving {save_opt:.2f} %")

    # Fig. 14 and the method comparison -----------------------------------------------
    fig14 = figures / "fig14_convergence.png"
    convergence_figure(coast_runs, optimum[147.0].energy_j, budget, fig14)
    say(f"wrote {fig14}")
    fig15 = figures / "planned_profiles_147.png"
    profiles_figure(p147, [rr147[0], optimum[147.0], cruise], fig15)
    say(f"wrote {fig15}")
    all_runs = {147.0: coast_runs, 153.0: run_seeds(qingdao(153.0), seeds, budget)}
    alone = {"rr-abc": [1, 2, 3], "abc": [1], "ga": [1, 2]}
    walls = {t: single_walls(qingdao(t), budget, alone) for t in all_runs}
    rows = []
    for t, runs in all_runs.items():
        for m, results in runs.items():
            gaps = [100 * (r.energy_j / optimum[t].energy_j - 1) for r in results]
            same = [equal_time_gap(r) for r in results]
            errs = [abs(r.time_error_s) for r in results]
            funs = [r.fun for r in results]
            rows.append([f"{t:g}", m, f"{np.median(funs) / 1e3:,.0f}",
                         f"{np.median(gaps):+.2f} %", f"{max(gaps):+.2f} %",
                         f"{np.median(same):+.2f} % / {max(same):+.2f} %",
                         f"{max(errs):.2f}", f"{max(r.peak_jerk_mps3 for r in results):.2f}",
                         f"{np.median(walls[t][m]):.2f}"])
            say(f"T={t:g} {m}: median fitness {np.median(funs) / 1e3:,.0f} kJ, median gap "
                f"{np.median(gaps):+.2f} %, worst {max(gaps):+.2f} %, worst |T_err| "
                f"{max(errs):.2f} s, median wall alone {np.median(walls[t][m]):.2f} s")
    md += ["### Fig. 14: RR-ABC, ABC and GA at an equal budget", "",
           f"![Fig. 14](docs/figures/{fig14.name})", "",
           f"Each method: {seeds} seeds, {budget} evaluations, tuned on T = 150 s "
           "(docs/PLANNING.md). Gap = energy above the exact optimum at the same T_D. The "
           "seeds of a method run together (`plan_many`: identical results, one decode per "
           "round for all seeds); the wall column times runs alone (RR-ABC seeds 1-3, GA "
           "seeds 1-2, ABC seed 1, median).", ""]
    md += table(["T_D [s]", "method", "median fitness [kJ]", "median gap", "worst gap",
                 "gap at own T_R (median / worst)", "worst abs T_error [s]",
                 "worst peak jerk [m/s^3]", "wall of a run alone [s]"], rows)
    md.append("")
    for t, runs in all_runs.items():
        finals = {m: float(np.median([r.fun for r in runs[m]])) for m in HEURISTICS}
        reach = []
        for r in runs["rr-abc"]:
            hit = [nf for nf, best in r.history if best <= finals["abc"]]
            reach.append(hit[0] if hit else np.inf)
        others = [m for m in ("abc", "ga") if finals["rr-abc"] >= finals[m]]
        verdict = ("beats ABC's and GA's" if not others else
                   "does NOT beat " + " and ".join(f"{m.upper()}'s" for m in others))
        gaps = [100 * (r.energy_j / optimum[t].energy_j - 1) for r in runs["rr-abc"]]
        terr = max(abs(r.time_error_s) for r in runs["rr-abc"])
        within = "every" if max(gaps) <= 2.0 else f"NOT every ({sum(g > 2 for g in gaps)} miss)"
        md.append(f"At {t:g} s RR-ABC's median final fitness ({finals['rr-abc'] / 1e3:,.0f} kJ) "
                  f"{verdict} (ABC {finals['abc'] / 1e3:,.0f}, GA {finals['ga'] / 1e3:,.0f} kJ); "
                  f"RR-ABC reaches ABC's median final fitness after a median of "
                  f"{np.median(reach):.0f} evaluations (ABC: {budget}); {within} RR-ABC seed is "
                  f"within 2 % of the optimum (worst {max(gaps):+.2f} %), worst |T_error| "
                  f"{terr:.2f} s.")
        say(md[-1])
    md.append("")
    say(f"RR-ABC default run ({DEFAULT_BUDGET} evaluations) wall times above; see the table.")

    # TTOBench ------------------------------------------------------------------------
    tto = ttobench_problem()
    cpu0 = time.process_time()
    opt = plan(tto, "optimal")
    cpu = time.process_time() - cpu0
    rr = plan(tto, "rr-abc", rng=np.random.default_rng(1))
    diff = 100 * (opt.energy_j / 1e3 / MS_EETC_KJ - 1)
    md += ["### External reference: TTOBench CH_Stadelhofen_Altstetten, stop 0 -> 1", "",
           "1690 m, CH_Stadler_FLIRT_TPF without regenerative braking, line limits only, "
           "1.1 m/s^2 limits kept, 0.1 m/s at start and stop, T_D = 107.6 s. The published "
           "NLP solver ms-eetc reports 13,175 kJ in about 8-11 s CPU.", ""]
    md += table(["method", "T_R [s]", "energy [kJ]", "vs ms-eetc", "certified bound [kJ]",
                 "wall [s]", "CPU [s]"], [
        ["exact optimum (DP)", f"{opt.running_time_s:.2f}", f"{opt.energy_j / 1e3:,.1f}",
         f"{diff:+.3f} %", f"{opt.lower_bound_j / 1e3:,.1f}", f"{opt.wall_time_s:.2f}",
         f"{cpu:.2f}"],
        ["RR-ABC (seed 1)", f"{rr.running_time_s:.2f}", f"{rr.energy_j / 1e3:,.1f}",
         f"{100 * (rr.energy_j / 1e3 / MS_EETC_KJ - 1):+.3f} %", "-", f"{rr.wall_time_s:.2f}",
         "-"]])
    say(f"TTOBench: optimum {opt.energy_j / 1e3:,.1f} kJ ({diff:+.3f} % vs ms-eetc) in "
        f"{opt.wall_time_s:.2f} s wall / {cpu:.2f} s CPU; RR-ABC {rr.energy_j / 1e3:,.1f} kJ")
    load = os.getloadavg()[0]
    md += ["", f"Benchmark run time: {time.perf_counter() - started:.0f} s wall, "
           f"{time.process_time():.0f} s CPU of this process (load average {load:.1f} at the "
           f"end, {os.cpu_count()} cores shared with other jobs).", ""]
    write_section("planner", "\n".join(md), out)
    say(f"wrote {out}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 seeds instead of 10")
    parser.add_argument("--tune", action="store_true", help="print the tuning grid and exit")
    parser.add_argument("--tune-refinement", action="store_true",
                        help="print RR-ABC's refinement tuning (round three) and exit")
    parser.add_argument("--budget", type=int, default=DEFAULT_BUDGET)
    parser.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    parser.add_argument("--figures", default=str(ROOT / "docs" / "figures"))
    args = parser.parse_args(argv)
    if args.tune:
        tune(3 if args.quick else 5, args.budget)
        return 0
    if args.tune_refinement:
        tune_refinement(args.budget)
        return 0
    benchmark(3 if args.quick else 10, args.budget, Path(args.out), Path(args.figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
