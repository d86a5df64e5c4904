"""ament_python package metro_ato; also installs with plain pip into a venv.

The hot modules (metro_ato/_compiled.py) are compiled with mypyc when mypy and a
C compiler are there; otherwise, or with METRO_ATO_PURE_PYTHON=1, the package installs as pure
Python (the same code, about 3x slower in the closed loop and 8x in the planners' decoder)
and says so.
"""
import importlib.util
import os
import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_ext import build_ext

PACKAGE = "metro_ato"
HERE = Path(__file__).resolve().parent
_SOURCES: dict[str, str] = {}  # {module: digest} of the sources handed to mypyc


def _compiled_spec():
    """metro_ato/_compiled.py loaded by path (the package is not importable yet)."""
    spec = importlib.util.spec_from_file_location("_metro_ato_compiled",
                                                  HERE / PACKAGE / "_compiled.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _ext_modules():
    compiled = _compiled_spec()
    if os.environ.get(compiled.PURE_ENV, "") not in ("", "0"):
        print(f"metro_ato: {compiled.PURE_ENV} is set: pure Python", file=sys.stderr)
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:
        print("metro_ato: mypy (mypyc) is not installed: pure Python", file=sys.stderr)
        return []
    _SOURCES.update(compiled.digests())  # what mypyc translates now; recorded once built
    paths = [str(compiled.source_path(m).relative_to(HERE)) for m in compiled.COMPILED_MODULES]
    return mypycify(paths, opt_level="3", group_name="metro_ato_core")



class OptionalBuildExt(build_ext):
    """A failed C build (no compiler) leaves the pure-Python package, with a warning. The
    manifest of compiled sources is written only after a build succeeded (and removed when
    one fails), so an old extension is never taken for the new source."""

    def run(self):
        compiled = _compiled_spec()
        targets = [HERE / PACKAGE / compiled.MANIFEST]
        if not self.inplace:
            targets.append(Path(self.build_lib) / PACKAGE / compiled.MANIFEST)
        for path in targets:
            path.unlink(missing_ok=True)
        try:
            super().run()
        except Exception as exc:  # noqa: BLE001 (distutils raises several unrelated types)
            print(f"metro_ato: compiling the core failed ({exc}): pure Python",
                  file=sys.stderr)
            return
        if _SOURCES:
            for path in targets:
                path.parent.mkdir(parents=True, exist_ok=True)
                compiled.write_manifest(path, _SOURCES)


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={PACKAGE: ["data/*.yaml", "data/*.md", "data/journeys/*", "data/ttobench/*",
                            "data/ttobench/*/*", "_compiled_manifest.json"]},
    ext_modules=_ext_modules(),
    cmdclass={"build_ext": OptionalBuildExt},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/msg_config", glob("msg_config/*.yaml") + glob("msg_config/*.json")),
        (f"share/{PACKAGE}/msg_config/sweeps", glob("msg_config/sweeps/*.yaml")),
    ],
    install_requires=["numpy", "scipy", "pyyaml", "matplotlib", "mypy_extensions",
                      # the sweep command (metro_ato/sweep)
                      "pyarrow", "tqdm", "psutil", "dask", "distributed"],
    python_requires=">=3.11",
    zip_safe=False,
    maintainer="metro_ato developers",
    description="Automatic Train Operation for metros (Wang et al., Energies 2020, 13, 6093)",
    license="BSD-2-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "metro_ato = metro_ato.cli.main:main",
            "line_data_server = metro_ato.nodes.line_server:main",
            "profile_planner = metro_ato.nodes.planner_node:main",
            "tracking_controller = metro_ato.nodes.controller_node:main",
            "train_plant = metro_ato.nodes.plant_node:main",
            "recorder = metro_ato.nodes.recorder:main",
            "run_ato = metro_ato.launch.run:main",
            "replay = metro_ato.launch.replay:main",
        ],
    },
)
