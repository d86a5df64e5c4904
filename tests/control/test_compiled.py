"""The compiled core (mypyc, metro_ato/_compiled.py) is in use, runs the same arithmetic as
its Python source, and a build that does not match the source is never used."""
from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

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


def _digest(profile_path: Path, pure: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k != _compiled.PURE_ENV}
    if pure:
        env[_compiled.PURE_ENV] = "1"
    out = subprocess.run([sys.executable, str(DIGEST_SCRIPT), str(profile_path)], env=env,
                         capture_output=True, text=True, timeout=300, check=True)
    return json.loads(out.stdout)


def test_compiled_and_pure_python_runs_are_bit_identical(planned_147, tmp_path):
    path = tmp_path / "profile.pkl"
    path.write_bytes(pickle.dumps(planned_147))
    pure = _digest(path, pure=True)
    assert pure["build"].startswith("pure Python"), pure["build"]
    other = _digest(path, pure=False)
    assert other["build"] == metro_ato.BUILD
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
    _compiled.write_manifest(root)
    assert _compiled.build_status(root, {}) == (True, "compiled (mypyc)")
    assert _compiled.build_status(root, {_compiled.PURE_ENV: "1"})[0] is False
    assert _compiled.build_status(root, {_compiled.PURE_ENV: "0"})[0] is True
    changed = _compiled.source_path("metro_ato.control.smc", root)
    changed.write_text(changed.read_text() + "x = 1\n")
    ok, why = _compiled.build_status(root, {})
    assert not ok and "older source of metro_ato.control.smc:" in why
