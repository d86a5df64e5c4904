"""The core modules that run compiled, and the switch back to their Python source.

setup.py compiles COMPILED_MODULES with mypyc (the same source, type-checked by mypy and
translated to C: the closed loop's hot path, docs/CONTROL.md "Speed", and the planners'
driving law, docs/BUILD.md) and records in
MANIFEST the SHA-256 of each source it compiled. When `metro_ato` is imported, the compiled
modules are used only if every one of them is built and was built from the source beside
it; otherwise, or with METRO_ATO_PURE_PYTHON=1, all of them load from their `.py` files (the
modules of one mypyc group call each other's compiled code directly, so they are never
mixed) and BUILD says why. A stale build also warns: the compiled code would not be the code
in the file.

Compiled, the parameter dataclasses and TrackingResult stay plain Python classes
(`@mypyc_attr(native_class=False)`) and the stateful classes are native but serializable and
open to Python subclasses: objects pickle, copy and subclass as they do from the source
(tests/control/test_compiled.py). One difference remains: an instance of a native class
takes no attribute its class does not declare (a subclass's instances do).
"""
from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Mapping

COMPILED_MODULES = (
    "metro_ato.control.base",
    "metro_ato.control.closed_loop",
    "metro_ato.control.dob",
    "metro_ato.control.overspeed",
    "metro_ato.control.pid",
    "metro_ato.control.predictor",
    "metro_ato.control.smc",
    "metro_ato.control.stopping",
    "metro_ato.control.supervision",
    "metro_ato.model.tables",
    "metro_ato.planning.driving_law",
    "metro_ato.plant.actuator",
    "metro_ato.plant.atp",
    "metro_ato.plant.train_plant",
    "metro_ato.plant.trip",
)
MANIFEST = "_compiled_manifest.json"   # beside this file: {module: sha256 of its source}
PURE_ENV = "METRO_ATO_PURE_PYTHON"
PACKAGE_DIR = Path(__file__).resolve().parent


def source_path(module: str, package_dir: Path = PACKAGE_DIR) -> Path:
    """metro_ato.control.smc -> <package>/control/smc.py"""
    return package_dir.joinpath(*module.split(".")[1:]).with_suffix(".py")


def source_digest(module: str, package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 of a module's source file, as the manifest records it."""
    return hashlib.sha256(source_path(module, package_dir).read_bytes()).hexdigest()


def _is_built(module: str, package_dir: Path) -> bool:
    src = source_path(module, package_dir)
    return any(src.with_suffix(suffix).exists()
               for suffix in importlib.machinery.EXTENSION_SUFFIXES)


def build_status(package_dir: Path = PACKAGE_DIR,
                 environ: Mapping[str, str] = os.environ) -> tuple[bool, str]:
    """(use the compiled modules, why) for the installation in `package_dir`."""
    if environ.get(PURE_ENV, "") not in ("", "0"):
        return False, f"pure Python ({PURE_ENV} is set)"
    built = [m for m in COMPILED_MODULES if _is_built(m, package_dir)]
    if not built:
        return False, "pure Python (not compiled: see README, Speed)"
    if len(built) < len(COMPILED_MODULES):
        missing = sorted(set(COMPILED_MODULES) - set(built))
        return False, f"pure Python (partly compiled, missing {', '.join(missing)})"
    try:
        recorded = json.loads((package_dir / MANIFEST).read_text())
    except (OSError, ValueError):
        recorded = {}
    stale = [m for m in COMPILED_MODULES if recorded.get(m) != source_digest(m, package_dir)]
    if stale:
        return False, (f"pure Python (compiled from an older source of {', '.join(stale)}: "
                       f"rebuild with `make setup`, or set {PURE_ENV}=1)")
    return True, "compiled (mypyc)"


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Loads the compiled modules' `.py` files instead of their extension modules."""

    def find_spec(self, name, path=None, target=None):  # noqa: ANN001 (importlib protocol)
        if name not in COMPILED_MODULES:
            return None
        return importlib.util.spec_from_file_location(name, source_path(name))


def activate() -> str:
    """Decide compiled or pure before any compiled module is imported; returns BUILD."""
    compiled, why = build_status()
    if not compiled:
        if "older source" in why:
            warnings.warn(f"metro_ato core: {why}", RuntimeWarning, stacklevel=3)
        if not any(isinstance(f, _SourceFinder) for f in sys.meta_path):
            sys.meta_path.insert(0, _SourceFinder())
    return why


def digests(package_dir: Path = PACKAGE_DIR) -> dict[str, str]:
    """{module: SHA-256 of its source} of the compiled modules."""
    return {m: source_digest(m, package_dir) for m in COMPILED_MODULES}


def write_manifest(path: Path, sources: Mapping[str, str]) -> None:
    """Record the sources a successful build compiled (setup.py)."""
    path.write_text(json.dumps(dict(sources), indent=1, sort_keys=True) + "\n")
