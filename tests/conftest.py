"""Shared fixtures: the default (Qingdao) scenario, the TTOBench data folder, the DDS
isolation of tests/graph (`ros_context`), and `mutate` for the bad-file tests."""
from __future__ import annotations

import copy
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


DELETE = object()


def mutate(doc, path, value):
    """Set (or delete, when value is DELETE) doc[path...] in a deep copy."""
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc
