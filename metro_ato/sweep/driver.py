"""Run a study: the points without a row, on an engine, each row stored as it comes back.

A plan study runs one task per point. A track study first computes the references its
points follow (one per distinct planning input, `expand.reference_id`; kept in
DIR/references/ across runs), shares them with the workers once, then runs one closed loop
per point. A point whose reference failed gets a row with that error.
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from metro_ato.sweep import worker
from metro_ato.sweep.engines import EngineFailure
from metro_ato.sweep.expand import Point, reference_id, reference_inputs
from metro_ato.sweep.params import ERROR_COLUMN
from metro_ato.sweep.spec import SweepSpec
from metro_ato.sweep.store import RESULTS, ResultStore


@dataclass
class SweepOutcome:
    """Counts and times of one sweep run."""
    points: int             # of the study
    already_done: int       # rows found in DIR when the run started
    ran: int                # rows written by this run
    failed: int             # of those, rows with an error
    wall_s: float
    worker_cpu_s: float     # CPU time of the workers over the run (processes or threads)
    loop_cpu_s: float       # of which in run_closed_loop (sum of the rows' loop_cpu_s)
    failed_total: int       # rows with an error in the whole table
    results: Path


def show_progress(quiet: bool) -> bool:
    """A progress bar on a terminal; none with --quiet, in CI or when stderr is a file."""
    return not quiet and sys.stderr.isatty() and not os.environ.get("CI")


def _bar(total: int, label: str, enabled: bool):
    from tqdm import tqdm  # noqa: PLC0415 (only for a sweep)
    return tqdm(total=total, desc=label, unit="pt", disable=not enabled, dynamic_ncols=True,
                smoothing=0.1, file=sys.stderr)


def run_sweep(spec: SweepSpec, points: list[Point], out_dir: Path, engine: Any, *,
              spec_text: str, progress: bool = False, retry_failed: bool = False,
              csv: bool = False) -> SweepOutcome:
    """Run the points of `spec` that have no row in `out_dir` on `engine` (started, unless
    every point has its row already)."""
    start = time.perf_counter()
    store = ResultStore(out_dir, spec, len(points), spec_text)
    cpu_start = None
    ran = failed = 0
    loop_cpu_s = 0.0
    try:
        done = store.finished_ids(retry_failed)
        todo = [p for p in points if p.point_id not in done]
        handles: dict[str, Any] = {}
        failures: dict[str, str] = {}
        if todo:
            cpu_start = engine.worker_cpu_s()
            if spec.run != "plan":
                handles, failures = _references(todo, engine, store, progress)
        rows = _rows(spec, todo, engine, handles, failures) if todo else iter(())
        with _bar(len(todo), spec.name, progress) as bar:
            bar.set_postfix_str("failed 0", refresh=False)
            for row in rows:
                store.append(row)
                ran += 1
                if row.get(ERROR_COLUMN) is not None:
                    failed += 1
                    bar.set_postfix_str(f"failed {failed}", refresh=False)
                loop_cpu_s += row.get("loop_cpu_s") or 0.0
                bar.update(1)
    finally:
        table = store.finish(csv=csv)
    return SweepOutcome(points=len(points), already_done=len(points) - len(todo), ran=ran,
                        failed=failed, wall_s=time.perf_counter() - start,
                        worker_cpu_s=0.0 if cpu_start is None
                        else engine.worker_cpu_s() - cpu_start,
                        loop_cpu_s=loop_cpu_s,
                        failed_total=len(table) - table.column(ERROR_COLUMN).null_count,
                        results=out_dir / RESULTS)


def _record(p: Point) -> dict[str, Any]:
    return {"point": p.index, "point_id": p.point_id, **p.inputs}


def _rows(spec: SweepSpec, todo: list[Point], engine, handles: dict[str, Any],
          failures: dict[str, str]) -> Iterable[dict[str, Any]]:
    by_key = {p.point_id: p for p in todo}
    if spec.run == "plan":
        tasks = ((p.point_id, (_record(p),)) for p in todo)
        yield from _results(engine.run(worker.run_plan_point, tasks), by_key)
        return
    tasks = []
    for p in todo:
        rid = reference_id(p.inputs)
        if rid in failures:
            yield worker.failed_row(_record(p), f"its reference failed: {failures[rid]}")
        else:
            tasks.append((p.point_id, (_record(p), handles[rid], spec.run == "plan+track")))
    yield from _results(engine.run(worker.run_track_point, tasks), by_key)


def _results(outcomes, by_key: dict[str, Point]) -> Iterable[dict[str, Any]]:
    for key, value in outcomes:
        if isinstance(value, EngineFailure):
            yield worker.failed_row(_record(by_key[key]), value.message)
        else:
            yield value


def _references(todo: list[Point], engine, store: ResultStore,
                progress: bool) -> tuple[dict[str, Any], dict[str, str]]:
    """Handles of the references of `todo` (computed when not in DIR/references/ yet) and
    the errors of those that failed."""
    needed: dict[str, dict[str, Any]] = {}
    for p in todo:
        needed.setdefault(reference_id(p.inputs), reference_inputs(p.inputs))
    folder = store.references_dir
    missing = [rid for rid in needed if not (folder / f"{rid}.npz").exists()]
    failures: dict[str, str] = {}
    if missing:
        tasks = ((rid, (needed[rid], rid)) for rid in missing)
        with _bar(len(missing), "references", progress) as bar:
            for rid, payload in engine.run(worker.compute_reference, tasks):
                if isinstance(payload, EngineFailure):
                    failures[rid] = payload.message
                elif ERROR_COLUMN in payload:
                    failures[rid] = payload[ERROR_COLUMN]
                else:
                    worker.save_reference(payload, folder / f"{rid}.npz")
                bar.update(1)
    handles = {rid: engine.share(rid, str(folder / f"{rid}.npz"))
               for rid in needed if rid not in failures}
    return handles, failures


def describe(outcome: SweepOutcome, engine_name: str, workers: int) -> str:
    """The one-paragraph summary `sweep` prints."""
    share = (f"; closed loop {100 * outcome.loop_cpu_s / outcome.worker_cpu_s:.1f} % of "
             f"{outcome.worker_cpu_s:.1f} s worker CPU"
             if outcome.loop_cpu_s > 0 and outcome.worker_cpu_s > 0 else "")
    rate = f", {outcome.ran / outcome.wall_s:.1f} points/s" if outcome.ran else ""
    return (f"{outcome.points} points: {outcome.already_done} already done, {outcome.ran} run "
            f"({outcome.failed} failed) in {outcome.wall_s:.1f} s on {engine_name} with "
            f"{workers} worker(s){rate}{share}\nwrote {outcome.results}")

