"""Small studies for the sweep tests: a few short Qingdao runs on a cruise-mode plan (the
cheapest planner), so a sweep through a real process pool takes seconds."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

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
def small_run(tmp_path_factory) -> tuple[Path, Path]:
    """(spec, out) of SMALL_TRACK run on the local pool, 2 workers, with the CSV copy."""
    from metro_ato.cli.main import main
    folder = tmp_path_factory.mktemp("small_run")
    spec = write_spec(folder, SMALL_TRACK)
    out = folder / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--csv",
                 "--quiet"]) == 0
    return spec, out
