"""Bad specs and bad engines: `sweep` exits 2 with one line naming the spec field (or the
scheduler) before any work starts: no output folder is made."""
from __future__ import annotations

import copy

import pytest

from metro_ato.cli.main import main
from tests.sweep.conftest import SMALL_TRACK, write_spec


def _variant(path: list, value) -> dict:
    spec = copy.deepcopy(SMALL_TRACK)
    node = spec
    for key in path[:-1]:
        node = node.setdefault(key, {})
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return spec


_DELETE = object()

CASES = [
    # unknown fields
    (["grd"], {"delay_s": [0.5]}, ["grd: unknown field", "did you mean 'grid'"]),
    (["grid", "delay"], [0.5], ["grid.delay: unknown field", "did you mean 'delay_s'"]),
    (["random", "draws", "mass_error"], {"uniform": [0, 1]},
     ["random.draws.mass_error: unknown field", "did you mean 'mass_error_pct'"]),
    (["fixed", "controller"], "smc", ["fixed.controller", "'smc' is not allowed",
                                      "atsmc-dob"]),
    (["run"], "simulate", ["run: 'simulate' is not allowed", "plan, track, plan+track"]),
    # ranges the core rejects, named by the spec field that set them
    (["grid", "delay_s"], [0.5, -1.0], ["grid.delay_s:", "PlantParams.delay_s = -1.0",
                                        "expected a finite number >= 0"]),
    (["fixed", "lag_s"], 0.0, ["fixed.lag_s:", "lag_s = 0.0", "tau > 0"]),
    (["random", "draws", "mass_error_pct"], {"uniform": [-80, -60]},
     ["random.draws.mass_error_pct (draw ", "mass_error_pct", ">= -50"]),
    (["fixed", "trip_time_s"], 120.0, ["fixed.trip_time_s:", "below the minimum running time",
                                       "on Qingdao Metro Line 6", "choose a trip time >= 14"]),
    (["fixed", "dt_s"], 2.0, ["fixed.dt_s:", "dt_s = 2.0"]),
    (["fixed", "section"], [0, 5], ["fixed.section:", "[0, 5]", "stops 0 to 1"]),
    (["fixed", "direction"], "sideways", ["fixed.direction", "'sideways'", "up, down"]),
    (["fixed", "plan_seed"], -1, ["fixed.plan_seed:", "plan_seed = -1 is not allowed: "
                                     "expected a seed >= 0"]),
    (["fixed", "to_stop"], 3, ["fixed.to_stop:", "set through section: [from_stop, to_stop]"]),
    # empty grids and draws
    (["grid", "delay_s"], [], ["grid.delay_s: an empty list"]),
    (["grid"], {}, ["grid: empty"]),
    (["random", "count"], 0, ["random.count: 0 is not allowed"]),
    # fields in the wrong place
    (["fixed", "delay_s"], 0.5, ["delay_s", "also set in"]),
    (["fixed", "trip_time_s"], _DELETE, ["no trip time"]),
]


@pytest.mark.parametrize("path,value,fragments", CASES,
                         ids=[".".join(c[0]) + ("-deleted" if c[1] is _DELETE
                                                else f"={c[1]!r}"[:30]) for c in CASES])
def test_bad_spec_exits_2_with_one_line(tmp_path, capsys, path, value, fragments):
    spec = write_spec(tmp_path, _variant(path, value))
    out = tmp_path / "out"
    code = main(["sweep", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert str(spec) in lines[0]
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert not out.exists()


def test_plan_study_rejects_track_fields(tmp_path, capsys):
    spec = write_spec(tmp_path, {"run": "plan", "fixed": {"trip_time_s": 150},
                                 "grid": {"controller": ["pid"]}})
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "grid.controller: 'controller' has no effect in a 'plan' study" in err


def test_unreachable_scheduler_exits_2_before_any_work(tmp_path, capfd):
    spec = write_spec(tmp_path, SMALL_TRACK)
    out = tmp_path / "out"
    code = main(["sweep", str(spec), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9",
                 "--connect-timeout", "1"])
    err = capfd.readouterr().err
    assert code == 2, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: --scheduler tcp://127.0.0.1:9: cannot reach the Dask "
                           "scheduler within 1 s"), err
    assert not out.exists()


def test_scheduler_address_is_checked_by_argparse(tmp_path, capsys):
    spec = write_spec(tmp_path, SMALL_TRACK)
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--scheduler", "localhost"])
    assert exc.value.code == 2
    assert "expected a scheduler address such as tcp://HOST:8786" in capsys.readouterr().err


def test_folder_of_another_study_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.json").write_text('{"study": "other", "digest": "0", "spec": "x.yaml"}')
    spec = write_spec(tmp_path, SMALL_TRACK)
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "holds the results of another spec (study 'other'" in err
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]


def test_missing_and_malformed_spec_files(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "none.yaml: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("run: track\ngrid: [1, 2\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "invalid YAML" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_report_of_a_folder_without_a_sweep(tmp_path, capsys):
    assert main(["sweep-report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {tmp_path}: no sweep.json: not a sweep folder (expected the --out " \
        "folder of `python -m metro_ato sweep`)"
