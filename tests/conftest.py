"""Shared fixtures: the default (Qingdao) scenario, the TTOBench data folder, and the DDS
isolation of tests/graph (`ros_context`)."""
from __future__ import annotations

from pathlib import Path

import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.safety import compute_safety_limits
from tests.graph.conftest import ros_context  # noqa: F401 (DDS isolation, for every folder)

REPO = Path(__file__).resolve().parents[1]


def _find_ttobench() -> Path:
    for base in [REPO, *REPO.parents]:
        candidate = base / "shared" / "data" / "ttobench"
        if candidate.is_dir():
            return candidate
    raise RuntimeError("shared/data/ttobench not found beside the repository")


TTOBENCH = _find_ttobench()


@pytest.fixture(scope="session")
def qingdao():
    vehicle, line = load_train(), load_interval()
    return vehicle, line, compute_safety_limits(vehicle, line)
