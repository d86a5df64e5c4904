#!/usr/bin/env python3
"""Regenerate the sweep section of BENCHMARKS.md (docs/SWEEPS.md).

1. Throughput: the same closed-loop sweep (Qingdao, 147 s RR-ABC reference planned once
   beforehand, the robustness spec's random trains) on the local pool and on a Dask
   LocalCluster, with 1 and with 2 workers: points per worker CPU second, wall time, the
   speed-up of 2 workers (target >= 1.8x on this 2-core machine).
2. Overhead: msg_config/sweeps/robustness_mc.yaml (1,000 points) on the local pool, 2 workers:
   the split of the workers' CPU time (target >= 90 % in run_closed_loop).
3. Kill and resume: the same study started again in a subprocess, SIGKILLed (process group)
   half-way, run again; its table against the uninterrupted one of step 2.

The machine's load average is printed with every wall-clock figure.

    python scripts/bench_sweep.py            # a few minutes
    python scripts/bench_sweep.py --quick    # smaller sweeps, no BENCHMARKS.md update
"""
from __future__ import annotations

import argparse
import copy
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import yaml

import metro_ato
from metro_ato.sweep.driver import run_sweep
from metro_ato.sweep.engines import DaskEngine, LocalEngine
from metro_ato.sweep.expand import expand
from metro_ato.sweep.params import TIMING_COLUMNS
from metro_ato.sweep.spec import load_spec, parse_spec
from metro_ato.sweep.store import REFERENCES, read_rows
from metro_ato.sweep.worker import load_reference

from benchmarks_md import write_section  # noqa: E402  (scripts/ is on sys.path)

REPO = Path(__file__).resolve().parents[1]
ROBUSTNESS = REPO / "msg_config" / "sweeps" / "robustness_mc.yaml"


def load() -> float:
    return os.getloadavg()[0]


def throughput_spec(draws: int) -> dict:
    """The robustness study with `draws` trains per controller."""
    doc = yaml.safe_load(ROBUSTNESS.read_text())
    doc = copy.deepcopy(doc)
    doc["study"] = f"throughput_{draws}"
    doc["random"]["count"] = draws
    return doc


def run_once(doc: dict, engine, folder: Path, references: Path | None) -> dict:
    """One sweep of `doc` on a started engine in a fresh folder (references copied in)."""
    spec = parse_spec(doc, f"{doc['study']}.yaml")
    points = expand(spec)
    out = folder / f"{engine.name}-{engine.workers}"
    if references is not None:
        shutil.copytree(references, out / REFERENCES)
    load_start = load()
    cpu = time.process_time()
    outcome = run_sweep(spec, points, out, engine, spec_text=yaml.safe_dump(doc))
    driver_cpu_s = time.process_time() - cpu
    return {"engine": engine.name, "workers": engine.workers, "points": outcome.ran,
            "failed": outcome.failed, "wall_s": outcome.wall_s,
            "worker_cpu_s": outcome.worker_cpu_s, "loop_cpu_s": outcome.loop_cpu_s,
            "driver_cpu_s": driver_cpu_s, "load_start": load_start, "load_end": load(),
            "out": out}


def started(engine, starts: dict):
    t = time.perf_counter()
    engine.start()
    starts[(engine.name, engine.workers)] = time.perf_counter() - t
    return engine


CONFIGS = (("local", 1), ("local", 2), ("dask-local", 1), ("dask-local", 2))


def make_engine(name: str, workers: int):
    return LocalEngine(workers) if name == "local" else DaskEngine(None, workers=workers)


def throughput(draws: int, repeats: int, folder: Path) -> tuple[dict, dict]:
    """{config: [run, ...]} over `repeats` rounds of the four configurations in turn (the
    machine is shared: the best of the rounds is the figure least disturbed by other jobs)."""
    doc = throughput_spec(draws)
    warm = LocalEngine(1)  # the shared reference, planned once (not part of the figures)
    started(warm, {})
    try:
        first = run_once(dict(doc, random=dict(doc["random"], count=1)), warm, folder / "warm",
                         None)
    finally:
        warm.close()
    references = first["out"] / REFERENCES
    runs: dict = {config: [] for config in CONFIGS}
    starts: dict = {}
    for round_ in range(repeats):
        for name, workers in CONFIGS:
            engine = started(make_engine(name, workers), starts)
            try:
                runs[(name, workers)].append(
                    run_once(doc, engine, folder / f"round{round_}", references))
            finally:
                engine.close()
            r = runs[(name, workers)][-1]
            print(f"  round {round_ + 1}: {name:>10} x{workers}: {r['wall_s']:.1f} s wall, "
                  f"{r['points'] / r['worker_cpu_s']:.2f} points per worker CPU s, load "
                  f"{r['load_end']:.1f}", flush=True)
    return runs, starts


def overhead(spec_path: Path, folder: Path) -> tuple[dict, dict]:
    spec = load_spec(str(spec_path))
    points = expand(spec)
    engine = LocalEngine(2)
    engine.start()
    try:
        load_start = load()
        outcome = run_sweep(spec, points, folder / "robustness", engine,
                            spec_text=spec_path.read_text())
    finally:
        engine.close()
    rows = read_rows(folder / "robustness").to_pylist()
    task_cpu = sum(r["worker_cpu_s"] for r in rows)
    plan_cpu = sum(load_reference(p)["cpu_s"]
                   for p in (folder / "robustness" / REFERENCES).glob("*.npz"))
    figures = {"points": len(rows), "failed": sum(r["error"] is not None for r in rows),
               "wall_s": outcome.wall_s, "worker_cpu_s": outcome.worker_cpu_s,
               "loop_cpu_s": outcome.loop_cpu_s, "assembly_cpu_s": task_cpu - outcome.loop_cpu_s,
               "reference_cpu_s": plan_cpu,
               "outside_cpu_s": outcome.worker_cpu_s - task_cpu - plan_cpu,
               "load_start": load_start, "load_end": load()}
    return figures, {r["point_id"]: r for r in rows}


def kill_and_resume(spec_path: Path, folder: Path, uninterrupted: dict) -> dict:
    out = folder / "killed"
    kill_at = len(uninterrupted) // 2
    command = [sys.executable, "-m", "metro_ato", "sweep", str(spec_path), "--out", str(out),
               "--workers", "2", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(command, cwd=REPO, env=env, start_new_session=True)
    seen = 0
    while proc.poll() is None:
        if (out / "sweep.json").exists():
            seen = len(read_rows(out))
            if seen >= kill_at:
                break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = {r["point_id"]: r for r in read_rows(out).to_pylist()}
    t = time.perf_counter()
    again = subprocess.run(command[:-1], cwd=REPO, env=env, capture_output=True, text=True)
    resume_s = time.perf_counter() - t
    final = read_rows(out).to_pylist()
    ids = [r["point_id"] for r in final]

    def strip(r: dict) -> dict:
        return {k: v for k, v in r.items() if k not in TIMING_COLUMNS}
    return {"killed_at_rows": len(kept), "returncode": again.returncode,
            "summary": again.stdout.strip().splitlines()[0] if again.stdout else again.stderr,
            "final_rows": len(final), "duplicates": len(ids) - len(set(ids)),
            "lost": sum(pid not in set(ids) for pid in kept),
            "rerun": sum(r != kept[r["point_id"]] for r in final if r["point_id"] in kept),
            "equal": [strip(r) for r in final] == [strip(uninterrupted[i]) for i in ids]
            and set(ids) == set(uninterrupted),
            "resume_s": resume_s}


def _busy_note(runs: dict) -> str:
    """A warning when other jobs held the cores: two workers then get no more CPU than one."""
    cores = os.cpu_count() or 1
    peak = max(max(r["load_start"], r["load_end"]) for rs in runs.values() for r in rs)
    if peak < cores:
        return ""
    return (f" The load average reached {peak:.1f} on {cores} cores: other jobs held the CPUs, "
            "so a second worker found no free core and this speed-up says little; run the "
            "script on a quiet machine.")


def report(runs: dict, starts: dict, over: dict, kill: dict, draws: int, repeats: int,
           started_at: datetime, total_s: float) -> str:
    lines = [
        "## Sweeps",
        "",
        f"Measured {started_at:%Y-%m-%d %H:%M} on {platform.machine()}, Python "
        f"{platform.python_version()}, {os.cpu_count()} cores shared with other jobs, core "
        f"{metro_ato.BUILD}, with `.venv/bin/python scripts/bench_sweep.py` ({total_s:.0f} s "
        "wall). Load averages are the 1-minute figure at the start and the end of each run.",
        "",
        f"**Throughput**: {4 * draws} closed-loop points (Qingdao, 147 s RR-ABC reference "
        "planned once beforehand and shared, the four controllers x "
        f"{draws} random trains of robustness_mc.yaml), {repeats} rounds of the four "
        "configurations in turn; the row is the round with the best wall time (all rounds' "
        "walls in brackets). Wall = the sweep from the first task to the table written "
        "(engine start apart, last round's figure); points per CPU second = points / CPU time "
        "of the worker processes; driver = CPU of the sweep process.",
        "",
        "| engine | workers | engine start [s] | wall [s] (rounds) | points/s | worker CPU [s] "
        "| points per worker CPU s | closed loop share | driver CPU [s] | load |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    best = {config: min(rs, key=lambda r: r["wall_s"]) for config, rs in runs.items()}
    for (name, workers), r in best.items():
        walls = ", ".join(f"{x['wall_s']:.1f}" for x in runs[(name, workers)])
        lines.append(
            f"| {name} | {workers} | {starts[(name, workers)]:.1f} | {r['wall_s']:.1f} "
            f"({walls}) | {r['points'] / r['wall_s']:.1f} | {r['worker_cpu_s']:.1f} | "
            f"{r['points'] / r['worker_cpu_s']:.2f} | "
            f"{100 * r['loop_cpu_s'] / r['worker_cpu_s']:.1f} % | {r['driver_cpu_s']:.1f} | "
            f"{r['load_start']:.1f} -> {r['load_end']:.1f} |")
    speedups = []
    for name in ("local", "dask-local"):
        one, two = best[(name, 1)], best[(name, 2)]
        speedups.append(f"{name} {one['wall_s'] / two['wall_s']:.2f}x")
    lines += ["", "Speed-up of 2 workers over 1 (best wall times): " + ", ".join(speedups)
              + " (target >= 1.8x)." + _busy_note(runs), ""]
    o = over
    share = 100 * o["loop_cpu_s"] / o["worker_cpu_s"]
    lines += [
        f"**Overhead**: {over['spec']}, {o['points']} points ({o['failed']} failed), local "
        f"pool, 2 workers, {o['wall_s']:.1f} s wall (load {o['load_start']:.1f} -> "
        f"{o['load_end']:.1f}). Worker CPU {o['worker_cpu_s']:.1f} s:",
        "",
        "| where | CPU [s] | share |",
        "|---|---|---|",
        f"| run_closed_loop | {o['loop_cpu_s']:.1f} | {share:.1f} % |",
        f"| point assembly (plant, controller, KPIs to a row) | {o['assembly_cpu_s']:.1f} | "
        f"{100 * o['assembly_cpu_s'] / o['worker_cpu_s']:.1f} % |",
        f"| the shared reference (RR-ABC plan, once) | {o['reference_cpu_s']:.1f} | "
        f"{100 * o['reference_cpu_s'] / o['worker_cpu_s']:.1f} % |",
        f"| outside the tasks (pool, pickling, first loads of line/train/limits) | "
        f"{o['outside_cpu_s']:.1f} | {100 * o['outside_cpu_s'] / o['worker_cpu_s']:.1f} % |",
        "",
        f"Closed loop {share:.1f} % of the worker time (target >= 90 %).",
        "",
        f"**Kill and resume**: the same study in a subprocess, SIGKILLed (its process group) "
        f"after {kill['killed_at_rows']} rows, then run again ({kill['resume_s']:.1f} s, exit "
        f"{kill['returncode']}: \"{kill['summary']}\"). Final table {kill['final_rows']} rows, "
        f"{kill['lost']} kept rows lost, {kill['duplicates']} duplicated, {kill['rerun']} kept "
        f"rows re-run; equal to the uninterrupted run's table (all but the timing columns): "
        f"{'yes' if kill['equal'] else 'NO'}.",
    ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="smaller sweeps (a check of the script); prints only")
    args = parser.parse_args()
    draws, repeats = (15, 1) if args.quick else (60, 3)
    started_at, t0 = datetime.now(), time.perf_counter()
    print(f"load average at the start: {load():.1f}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        folder = Path(tmp)
        runs, starts = throughput(draws, repeats, folder)
        spec_path = ROBUSTNESS
        if args.quick:  # 25 trains per controller
            spec_path = folder / "robustness_quick.yaml"
            spec_path.write_text(yaml.safe_dump(throughput_spec(25)))
        over, by_id = overhead(spec_path, folder)
        over["spec"] = spec_path.name
        print(f"overhead: closed loop {100 * over['loop_cpu_s'] / over['worker_cpu_s']:.1f} % "
              f"of {over['worker_cpu_s']:.1f} s", flush=True)
        kill = kill_and_resume(spec_path, folder, by_id)
        print(f"kill/resume: {kill}", flush=True)
    text = report(runs, starts, over, kill, draws, repeats, started_at,
                  time.perf_counter() - t0)
    print(text)
    if not args.quick:
        write_section("sweep", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
