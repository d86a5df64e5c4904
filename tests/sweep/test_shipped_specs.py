"""The studies shipped in msg_config/sweeps/ expand to the points docs/SWEEPS.md lists, and
every spec field is documented there."""
from __future__ import annotations

import pytest

from metro_ato.sweep.expand import expand, reference_id
from metro_ato.sweep.params import INPUTS
from metro_ato.sweep.spec import SECTION, load_spec
from tests.conftest import REPO

SPECS = REPO / "msg_config" / "sweeps"


@pytest.mark.parametrize("name,points,references", [
    ("table8_delay_grid.yaml", 64, 1),
    ("robustness_mc.yaml", 1000, 1),
    ("energy_vs_trip_time.yaml", 156, None),
])
def test_shipped_spec_expands(name, points, references):
    spec = load_spec(str(SPECS / name))
    expanded = expand(spec)
    assert len(expanded) == points
    docs = (REPO / "docs" / "SWEEPS.md").read_text()
    assert f"| `{name}` | {points:,} |" in docs
    if references is not None:  # track studies share one plan
        assert len({reference_id(p.inputs) for p in expanded}) == references


def test_energy_study_covers_every_section():
    points = expand(load_spec(str(SPECS / "energy_vs_trip_time.yaml")))
    sections = {(p.inputs["from_stop"], p.inputs["to_stop"]) for p in points}
    assert sections == {(k, k + 1) for k in range(13)}
    assert all(p.inputs["trip_time_s"] > 0 for p in points)


def test_every_field_is_documented():
    docs = (REPO / "docs" / "SWEEPS.md").read_text()
    for name in [n for n in INPUTS if n not in ("from_stop", "to_stop")] + [SECTION]:
        assert f"`{name}`" in docs, name
