"""Sweeps through the real engines: a point is the run the `track`/`plan` commands make, the
local pool and a Dask LocalCluster give the same rows, a failed point is a row, a dead worker
fails only its point, a finished study is not run again, and the report's numbers are the
rows'."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from metro_ato.cli.main import main
from metro_ato.sweep.driver import run_sweep
from metro_ato.sweep.engines import DaskEngine, EngineFailure, LocalEngine
from metro_ato.sweep.expand import expand
from metro_ato.sweep.params import ERROR_COLUMN, PLAN_KPIS, TIMING_COLUMNS, TRACK_KPIS
from metro_ato.sweep.report import _num, write_report
from metro_ato.sweep.spec import load_spec
from metro_ato.sweep.store import read_rows
from tests.sweep.conftest import SMALL_TRACK, write_spec


def rows_without_timing(out) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS}
            for row in read_rows(out).to_pylist()]


def test_local_pool_and_dask_give_the_same_rows(small_run, tmp_path, capsys):
    spec, out = small_run
    rows = rows_without_timing(out)
    assert [r["point"] for r in rows] == list(range(20))
    assert all(r[ERROR_COLUMN] is None and r["stopped"] for r in rows)
    assert len({r["avg_speed_error_mps"] for r in rows}) == 20  # 20 different runs
    dask_out = tmp_path / "dask"
    assert main(["sweep", str(spec), "--out", str(dask_out), "--engine", "dask-local",
                 "--workers", "2"]) == 0
    assert "on dask-local with 2 worker(s)" in capsys.readouterr().out
    assert rows_without_timing(dask_out) == rows


def test_dask_in_process_with_several_references(tmp_path):
    """Two plans (two trip times), each shared with the Dask workers once: every point gets
    its own, as on the local pool."""
    doc = {"run": "plan+track", "fixed": {"method": "cruise", "controller": "pid"},
           "grid": {"trip_time_s": [150.0, 156.0], "delay_s": [0.5, 1.0]}}
    spec_path = write_spec(tmp_path, doc)
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "local"), "--workers", "1",
                 "--quiet"]) == 0
    spec = load_spec(str(spec_path))
    engine = DaskEngine(None, workers=2, processes=False)
    engine.start()
    try:
        run_sweep(spec, expand(spec), tmp_path / "dask", engine, spec_text="")
    finally:
        engine.close()
    rows = rows_without_timing(tmp_path / "dask")
    assert rows == rows_without_timing(tmp_path / "local")
    assert len({(r["trip_time_s"], r["plan_running_time_s"]) for r in rows}) == 2
    assert all(abs(r["plan_running_time_s"] - r["trip_time_s"]) < 1.0 for r in rows)


def test_a_finished_study_runs_nothing_again(small_run, capsys):
    spec, out = small_run
    before = read_rows(out).to_pylist()
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 0
    assert "20 points: 20 already done, 0 run (0 failed)" in capsys.readouterr().out
    assert read_rows(out).to_pylist() == before  # timing columns too: nothing re-ran


def test_csv_copy_holds_the_table(small_run):
    _, out = small_run
    with open(out / "results.csv", newline="") as f:
        table = list(csv.DictReader(f))
    rows = read_rows(out).to_pylist()
    assert [r["point_id"] for r in table] == [r["point_id"] for r in rows]
    assert [float(r["stop_error_m"]) for r in table] == [r["stop_error_m"] for r in rows]


def test_report_tables_are_the_rows_statistics(small_run):
    _, out = small_run
    text, files = write_report(out)
    assert {p.name for p in files} == {"summary.md", "speed_error_by_controller.png"}
    rows = [r for r in read_rows(out).to_pylist() if r["controller"] == "pid"]
    speed = np.array([r["avg_speed_error_mps"] for r in rows])
    stop = np.abs([r["stop_error_m"] for r in rows])
    line = next(s for s in text.splitlines() if s.startswith("| pid |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1:4] == ["10", "0", "0"]  # points, failed, not stopped
    assert cells[4] == " / ".join(_num(v) for v in (np.median(speed), np.percentile(speed, 95),
                                                    speed.max()))
    assert cells[6] == " / ".join(_num(v) for v in (np.median(stop), np.percentile(stop, 95),
                                                    stop.max()))


def test_a_point_is_the_track_command(tmp_path, capsys):
    """Defaults as `track --trip-time`: RR-ABC seed 1, headroom 1/0.9/0.2 m/s; the supply and
    the objective as `--receptivity`, `--auxiliary-power-kw` and `--objective` set them."""
    spec = write_spec(tmp_path, {"run": "plan+track", "fixed": {
        "trip_time_s": 150.0, "controller": "pid", "delay_s": 1.0, "lag_s": 0.2,
        "mass_error_pct": 5.0, "noise_std_mps": 0.02, "seed": 7, "objective": "net",
        "receptivity": 0.5, "auxiliary_power_kw": 60.0}})
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    track_json = tmp_path / "track.json"
    assert main(["track", "--trip-time", "150", "--controller", "pid", "--delay", "1.0",
                 "--lag", "0.2", "--mass-error", "5", "--noise", "0.02", "--seed", "7",
                 "--objective", "net", "--receptivity", "0.5", "--auxiliary-power-kw", "60",
                 "--json", str(track_json)]) == 0
    kpis = json.loads(track_json.read_text())
    (row,) = read_rows(out).to_pylist()
    assert {k: row[k] for k in TRACK_KPIS} == {k: kpis[k] for k in TRACK_KPIS}
    assert row["auxiliary_kJ"] == pytest.approx(60.0 * row["running_time_s"])
    assert row["plan_auxiliary_kJ"] == pytest.approx(60.0 * row["plan_running_time_s"])
    assert row["plan_success"] and row["plan_time_error_s"] == pytest.approx(
        150.0 - row["plan_running_time_s"])


def test_a_plan_point_is_the_plan_command(tmp_path, capsys):
    spec = write_spec(tmp_path, {"run": "plan", "fixed": {"trip_time_s": 155.0},
                                 "grid": {"method": ["cruise", "ga"]},
                                 "cases": [{"plan_seed": 3, "budget": 300}]})
    out = tmp_path / "out"
    # one worker: a pool of two adds a process start-up, and small_run covers two workers
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    rows = read_rows(out).to_pylist()
    for row in rows:
        plan_json = tmp_path / f"{row['method']}.json"
        assert main(["plan", "--trip-time", "155", "--method", row["method"], "--seed", "3",
                     "--budget", "300", "--json", str(plan_json), "--quiet"]) == 0
        payload = json.loads(plan_json.read_text())
        assert row["plan_energy_kJ"] == payload["energy_kJ"]
        assert row["plan_evaluations"] == payload["evaluations"]
        assert set(PLAN_KPIS) <= set(row)


def test_plan_points_minimise_their_objective(tmp_path, capsys):
    """The exact optimum per objective and receptivity, as `plan --objective --receptivity`
    gives it: the fitness is the traction work, or the net electrical energy."""
    spec = write_spec(tmp_path, {"run": "plan", "fixed": {
        "trip_time_s": 150.0, "method": "optimal", "auxiliary_power_kw": 0.0},
        "grid": {"objective": ["traction", "net"], "receptivity": [1.0, 0.0]}})
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    rows = read_rows(out).to_pylist()
    assert [(r["objective"], r["receptivity"]) for r in rows] == [
        ("traction", 1.0), ("traction", 0.0), ("net", 1.0), ("net", 0.0)]
    electrical = ("electrical_drawn_kJ", "regenerated_kJ", "auxiliary_kJ",
                  "net_electrical_kJ")
    for row in rows:
        plan_json = tmp_path / f"{row['objective']}_{row['receptivity']:g}.json"
        assert main(["plan", "--trip-time", "150", "--method", "optimal", "--objective",
                     row["objective"], "--receptivity", str(row["receptivity"]),
                     "--auxiliary-power-kw", "0", "--json", str(plan_json), "--quiet"]) == 0
        payload = json.loads(plan_json.read_text())
        assert row["plan_energy_kJ"] == payload["energy_kJ"]
        assert {k: row[f"plan_{k}"] for k in electrical} == {k: payload[k] for k in electrical}
        assert row["plan_lower_bound_kJ"] == payload["lower_bound_kJ"]
        minimised = (row["plan_net_electrical_kJ"] if row["objective"] == "net"
                     else row["plan_energy_kJ"])
        assert row["plan_fitness_kJ"] == pytest.approx(minimised, rel=1e-6)
        assert 0.0 <= row["plan_gap_pct"] < 1.0
    by = {(r["objective"], r["receptivity"]): r for r in rows}
    assert by[("net", 0.0)]["plan_regenerated_kJ"] == 0.0
    assert by[("net", 1.0)]["plan_regenerated_kJ"] > 0.0


def test_a_failed_point_is_a_row(tmp_path, capsys):
    """A 148 s coast reference cannot be driven (the coast driver uses 90 % traction): its
    points fail in the worker, the 153 s ones run."""
    spec = write_spec(tmp_path, {"run": "track", "fixed": {"reference": "coast",
                                                           "controller": "pid"},
                                 "grid": {"trip_time_s": [148.0, 153.0]}})
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 1
    assert "1 point(s) failed: their rows hold the error" in capsys.readouterr().out
    failed, ok = read_rows(out).to_pylist()
    assert failed[ERROR_COLUMN].startswith("its reference failed: InfeasibleError: "
                                           "trip_time_s = 148 s is too short")
    assert failed["stop_error_m"] is None
    assert ok[ERROR_COLUMN] is None and ok["stopped"]
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1",
                 "--retry-failed"]) == 1
    assert "2 points: 1 already done, 1 run (1 failed)" in capsys.readouterr().out
    assert len(read_rows(out)) == 2


def test_a_dead_worker_fails_only_its_point():
    engine = LocalEngine(2)
    engine.start()
    try:
        from tests.sweep.crashing import double_or_die
        results = dict(engine.run(double_or_die, [(k, (k,)) for k in range(7)]))
    finally:
        engine.close()
    assert isinstance(results.pop(3), EngineFailure)
    assert results == {k: 2 * k for k in (0, 1, 2, 4, 5, 6)}


def test_a_down_point_runs_the_reversed_line(tmp_path):
    """direction: down plans the section of the line run the other way: Yizhuang 0 -> 1 down
    is the last section up, reversed (its gradients negated), so its minimum time differs."""
    from metro_ato.io import load_line, load_train
    from metro_ato.planning import PlanningProblem

    line = "ttobench:CN_Songjiazhuang_Yizhuang"
    spec = write_spec(tmp_path, {"run": "plan", "fixed": {
        "line": line, "train": "ttobench:CN_Beijing_Subway", "section": [0, 1],
        "method": "cruise", "trip_time_factor": 1.2}, "grid": {"direction": ["up", "down"]}})
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    rows = {r["direction"]: r for r in read_rows(out).to_pylist()}
    assert rows["up"][ERROR_COLUMN] is None and rows["down"][ERROR_COLUMN] is None
    train = load_train("ttobench:CN_Beijing_Subway")
    down = load_line(line).reversed().interval(0, 1)
    minimum = PlanningProblem(train, down, 1000.0).track.minimum_running_time_s
    assert rows["down"]["trip_time_s"] == pytest.approx(1.2 * minimum, abs=1e-3)
    assert rows["down"]["trip_time_s"] != pytest.approx(rows["up"]["trip_time_s"], rel=1e-3)
