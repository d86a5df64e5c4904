"""`python -m metro_ato line`: figures, JSON and plot of the default interval."""
import json
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import REPO, TTOBENCH


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "metro_ato", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def test_default_interval_json_and_plot(tmp_path):
    out = run_cli("line", "--json", str(tmp_path / "l.json"), "--plot", str(tmp_path / "l.png"))
    assert out.returncode == 0, out.stderr
    assert "min time" in out.stdout and "Qingdao" in out.stdout
    data = json.loads((tmp_path / "l.json").read_text())
    assert data["length_m"] == 2045
    assert data["min_running_time_line_limit_s"] == pytest.approx(142.5, abs=0.6)
    assert data["min_running_time_s"] > data["min_running_time_line_limit_s"]
    s, v = np.array(data["safety_limit"]["s_m"]), np.array(data["safety_limit"]["v_mps"])
    assert len(s) == len(v) > 1000 and s[-1] == 2045 and np.all(v > 0)
    assert (tmp_path / "l.png").stat().st_size > 20_000


def test_ttobench_interval_selection(tmp_path):
    out = run_cli("line", "--line", str(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json"),
                  "--train", str(TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json"),
                  "--from-stop", "1", "--to-stop", "2", "--json", str(tmp_path / "t.json"))
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["length_m"] == pytest.approx(1840.0)


@pytest.mark.parametrize("args, fragment", [
    (["line", "--from-stop", "-1"], "is negative"),
    (["line", "--from-stop", "x"], "not an integer"),
    (["line", "--bogus"], "unrecognized arguments"),
    (["nope"], "invalid choice"),
])
def test_bad_arguments_exit_2(args, fragment):
    out = run_cli(*args)
    assert out.returncode == 2 and fragment in out.stderr and "Traceback" not in out.stderr
