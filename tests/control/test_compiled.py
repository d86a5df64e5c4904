"""The compiled core (mypyc, metro_ato/_compiled.py) is in use, runs the same arithmetic as
its Python source, and a build that does not match the source is never used."""
from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import metro_ato
from metro_ato import _compiled

DIGEST_SCRIPT = Path(__file__).with_name("closed_loop_digest.py")


def test_the_installed_core_is_compiled():
    """`make setup` compiles the core (the 1000x closed-loop target depends on it)."""
    if os.environ.get(_compiled.PURE_ENV, "") not in ("", "0"):
        pytest.skip(f"{_compiled.PURE_ENV} is set: the pure-Python run of the suite")
    assert metro_ato.BUILD == "compiled (mypyc)", metro_ato.BUILD
    import metro_ato.control.smc as smc
    assert Path(smc.__file__).suffix == ".so", smc.__file__


def _start_digest(profile_path: Path, pure: bool) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != _compiled.PURE_ENV}
    if pure:
        env[_compiled.PURE_ENV] = "1"
    return subprocess.Popen([sys.executable, str(DIGEST_SCRIPT), str(profile_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _digest(run: subprocess.Popen) -> dict:
    out, err = run.communicate(timeout=300)
    assert run.returncode == 0, err
    return json.loads(out)


def test_compiled_and_pure_python_runs_are_bit_identical(planned_147, tmp_path):
    path = tmp_path / "profile.pkl"
    path.write_bytes(pickle.dumps(planned_147))
    runs = [_start_digest(path, pure=True), _start_digest(path, pure=False)]  # side by side
    try:
        pure, other = (_digest(run) for run in runs)
    finally:
        for run in runs:
            if run.poll() is None:
                run.kill()
                run.wait()
    assert pure["build"].startswith("pure Python"), pure["build"]
    assert other["build"] == _compiled.build_status(environ={})[1]
    assert other["digest"] == pure["digest"], (other["build"], pure["build"])


def _fake_install(root: Path, built: tuple[str, ...]) -> Path:
    """A package tree with the compiled modules' sources and empty extension files."""
    for module in _compiled.COMPILED_MODULES:
        src = _compiled.source_path(module, root)
        src.parent.mkdir(parents=True, exist_ok=True)
        src.write_text(f"# {module}\n")
        if module in built:
            src.with_suffix(".cpython-311-x86_64-linux-gnu.so").write_bytes(b"")
    return root


def test_build_status_names_why_the_core_runs_pure(tmp_path):
    every = _compiled.COMPILED_MODULES
    root = _fake_install(tmp_path / "none", ())
    assert _compiled.build_status(root, {}) == (False,
                                                "pure Python (not compiled: see README, Speed)")
    root = _fake_install(tmp_path / "part", every[1:])
    ok, why = _compiled.build_status(root, {})
    assert not ok and f"missing {every[0]}" in why
    root = _fake_install(tmp_path / "all", every)
    ok, why = _compiled.build_status(root, {})
    assert not ok and "older source" in why  # no manifest: nothing proves what was built
    _compiled.write_manifest(root / _compiled.MANIFEST, _compiled.digests(root))
    assert _compiled.build_status(root, {}) == (True, "compiled (mypyc)")
    assert _compiled.build_status(root, {_compiled.PURE_ENV: "1"})[0] is False
    assert _compiled.build_status(root, {_compiled.PURE_ENV: "0"})[0] is True
    changed = _compiled.source_path("metro_ato.control.smc", root)
    changed.write_text(changed.read_text() + "x = 1\n")
    ok, why = _compiled.build_status(root, {})
    assert not ok and "older source of metro_ato.control.smc:" in why


def test_the_core_objects_pickle_copy_and_subclass_as_python_objects(scenario,
                                                                       reference_153):
    """What users do with the core's objects works on the compiled build as on the source:
    parameters, plants, controllers and results pickle and deep-copy (a copy runs the same
    trip), and the plant takes a Python subclass with attributes of its own."""
    import copy

    from metro_ato.control import make_controller, run_closed_loop
    from metro_ato.plant import PlantParams, TrainPlant

    vehicle, line, limits = scenario
    params = PlantParams(delay_s=0.8, lag_s=0.2)
    assert pickle.loads(pickle.dumps(params)) == params == copy.deepcopy(params)
    plant = TrainPlant(vehicle, line, params, limits=limits)
    ctrl = make_controller("atsmc-dob", 0.8, 0.2, envelope=plant.nominal_tables)
    plant2, ctrl2 = pickle.loads(pickle.dumps((plant, ctrl)))
    plant3, ctrl3 = copy.deepcopy((plant, ctrl))
    runs = [run_closed_loop(reference_153, c, p, limit=limits.safety) for p, c in
            ((plant, ctrl), (plant2, ctrl2), (plant3, ctrl3))]
    assert runs[0].summary() == runs[1].summary() == runs[2].summary()
    result = pickle.loads(pickle.dumps(runs[0]))
    assert result.summary() == runs[0].summary()
    assert np.array_equal(result.v_mps, runs[0].v_mps)

    class CountingPlant(TrainPlant):
        def step(self, a_cmd_mps2):
            self.calls = getattr(self, "calls", 0) + 1
            return super().step(a_cmd_mps2)

    counting = CountingPlant(vehicle, line, params, limits=limits)
    res = run_closed_loop(reference_153, ctrl, counting, limit=limits.safety)
    assert counting.calls == round(counting.state.t_s / params.dt_s)  # every plant step
    assert res.summary() == runs[0].summary()
