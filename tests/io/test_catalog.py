"""Bundled data by name: every bundled file loads by its name, a path still works, an unknown
name gets "did you mean" and the list; `python -m metro_ato data` lists them all."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from metro_ato.cli.main import main
from metro_ato.errors import DataFileError
from metro_ato.io import load_interval, load_line, load_train
from metro_ato.io.catalog import TTOBENCH_DIR, bundled_lines, bundled_trains
from tests.conftest import REPO


def test_the_bundle_holds_the_licence_and_the_format_descriptions():
    for name in ("LICENSE", "SOURCE.txt", "tracks/README.md", "trains/README.md",
                 "journeys/README.md"):
        assert (TTOBENCH_DIR / name).is_file(), name
    assert "BSD 2-Clause" in (TTOBENCH_DIR / "LICENSE").read_text()
    assert "ttobench:CN_Songjiazhuang_Yizhuang" in bundled_lines()
    assert "ttobench:CN_Beijing_Subway" in bundled_trains()


@pytest.mark.parametrize("name", list(bundled_lines()))
def test_every_bundled_line_loads_by_name_and_by_path(name):
    by_name, by_path = load_line(name), load_line(str(bundled_lines()[name]))
    assert by_name.length_m == by_path.length_m and by_name.stations == by_path.stations


@pytest.mark.parametrize("name", list(bundled_trains()))
def test_every_bundled_train_loads_by_name(name):
    assert load_train(name).mass_kg == load_train(str(bundled_trains()[name])).mass_kg


def test_a_bare_ttobench_id_is_accepted_and_the_default_is_qingdao():
    assert load_train("CN_Beijing_Subway").name == "CN_Beijing_Subway"
    assert load_interval(None).length_m == load_interval("qingdao").length_m


@pytest.mark.parametrize("spec, kind, suggestion", [
    ("ttobench:CN_Songjiazhuang", "line", "ttobench:CN_Songjiazhuang_Yizhuang"),
    ("quingdao", "line", "qingdao"),
    ("beijing", "train", "ttobench:CN_Beijing_Subway"),
])
def test_an_unknown_name_suggests_the_closest_and_lists_the_bundle(spec, kind, suggestion):
    load = load_line if kind == "line" else load_train
    with pytest.raises(DataFileError) as info:
        load(spec)
    message = str(info.value)
    assert f"--{kind} {spec!r}: no bundled {kind} of that name" in message
    assert f"did you mean {suggestion!r}" in message
    assert "qingdao, ttobench:" in message


def test_a_missing_path_is_a_missing_file_not_a_name():
    with pytest.raises(DataFileError, match="not found"):
        load_line("some/dir/line.yaml")


def test_the_data_command_lists_every_bundled_name(tmp_path, capsys):
    out = tmp_path / "data.json"
    code = main(["data", "--json", str(out)])
    stdout = capsys.readouterr().out
    assert code == 0
    listed = json.loads(out.read_text())
    assert [r["name"] for r in listed["lines"]] == list(bundled_lines())
    assert [r["name"] for r in listed["trains"]] == list(bundled_trains())
    yizhuang = next(r for r in listed["lines"] if r["name"].endswith("Yizhuang"))
    assert yizhuang["stops"] == 14
    for name in [*bundled_lines(), *bundled_trains()]:
        assert name in stdout


def test_the_cli_exits_2_with_the_suggestion():
    """The entry point as a process: exit status 2 and one line on stderr."""
    proc = subprocess.run([sys.executable, "-m", "metro_ato", "line", "--line", "ttobench:CH"],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "ttobench:CH_Stadelhofen_Altstetten" in proc.stderr
