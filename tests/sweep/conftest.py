"""Small studies for the sweep tests: a few short Qingdao runs on a cruise-mode plan (the
cheapest planner), so a sweep through a real process pool takes seconds."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from metro_ato.sweep import engines
from metro_ato.sweep.engines import LocalEngine

# 2 controllers x 2 delays x 5 seeded trains = 20 closed loops, one shared plan.
SMALL_TRACK = {
    "study": "small_track",
    "run": "track",
    "fixed": {"trip_time_s": 150.0, "method": "cruise", "noise_std_mps": 0.01},
    "grid": {"controller": ["atsmc-dob", "pid"], "delay_s": [0.5, 1.0]},
    "random": {"count": 5, "seed": 11, "draws": {
        "mass_error_pct": {"normal": [0, 3], "clip": [-3.5, 3.5]},
        "seed": {"integers": [0, 1000]}}},
}


def write_spec(folder: Path, spec: dict, name: str = "spec.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def small_run(tmp_path_factory, kept_pools) -> tuple[Path, Path]:
    """(spec, out) of SMALL_TRACK run on the local pool, 2 workers, with the CSV copy."""
    from metro_ato.cli.main import main
    folder = tmp_path_factory.mktemp("small_run")
    spec = write_spec(folder, SMALL_TRACK)
    out = folder / "out"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(engines, "make_engine", _kept_make_engine(kept_pools))
        assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--csv",
                     "--quiet"]) == 0
    return spec, out


class _KeptLocalEngine(LocalEngine):
    """A local pool that outlives a sweep: the next sweep of the session with as many workers
    takes it as it is (a pool broken by a dead worker is replaced as in LocalEngine.run)."""

    def start(self) -> None:
        if self._pool is None:
            super().start()

    def close(self) -> None:
        pass

    def shut_down(self) -> None:
        super().close()


@pytest.fixture(scope="session")
def kept_pools():
    """{workers: engine} of the session's sweeps on the local pool; shut down (their
    processes joined) at the end of the session."""
    pools: dict[int, _KeptLocalEngine] = {}
    yield pools
    for engine in pools.values():
        engine.shut_down()


def _kept_make_engine(pools: dict[int, _KeptLocalEngine]):
    """engines.make_engine, with the local pool of `pools` for its worker count."""
    real = engines.make_engine

    def make_engine(engine, workers, scheduler, connect_timeout_s=10.0):
        made = real(engine, workers, scheduler, connect_timeout_s)
        if type(made) is not LocalEngine:
            return made
        if made.workers not in pools:
            pools[made.workers] = _KeptLocalEngine(made.workers)
        return pools[made.workers]
    return make_engine


@pytest.fixture(autouse=True)
def kept_local_pool(kept_pools, monkeypatch):
    """`sweep` on the local pool (the default engine) runs on a pool of the session: a test
    pays the pool's start (its workers importing the core) once per worker count, not once per
    sweep. The rows do not depend on the pool's age: a point's run is a function of its inputs
    (worker-side caches are keyed by file path, and the tests' paths differ). The pool itself
    (start, a dead worker, warm-up) is tested on an own LocalEngine (test_run.py)."""
    monkeypatch.setattr(engines, "make_engine", _kept_make_engine(kept_pools))
