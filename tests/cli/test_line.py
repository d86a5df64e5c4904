"""`python -m metro_ato line`: figures, JSON and plot of the default interval. The command runs
in-process (`main`); one bad argument goes through the real entry point, a process of its own."""
import json
import subprocess
import sys

import numpy as np
import pytest

from metro_ato.cli.main import main
from tests.conftest import REPO, TTOBENCH


def run_main(argv, capsys):
    """(exit code, stdout, stderr) of `python -m metro_ato ARGV`, run in this process."""
    try:
        code = main(argv)
    except SystemExit as exc:   # argparse's own errors
        code = exc.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_default_interval_json_and_plot(tmp_path, capsys):
    code, out, err = run_main(["line", "--json", str(tmp_path / "l.json"),
                               "--plot", str(tmp_path / "l.png")], capsys)
    assert code == 0, err
    assert "min time" in out and "Qingdao" in out
    data = json.loads((tmp_path / "l.json").read_text())
    assert data["length_m"] == 2045
    assert data["min_running_time_line_limit_s"] == pytest.approx(142.5, abs=0.6)
    assert data["min_running_time_s"] > data["min_running_time_line_limit_s"]
    s, v = np.array(data["safety_limit"]["s_m"]), np.array(data["safety_limit"]["v_mps"])
    assert len(s) == len(v) > 1000 and s[-1] == 2045 and np.all(v > 0)
    assert (tmp_path / "l.png").stat().st_size > 20_000


def test_ttobench_interval_selection(tmp_path, capsys):
    code, _, err = run_main(
        ["line", "--line", str(TTOBENCH / "tracks" / "CH_Stadelhofen_Altstetten.json"),
         "--train", str(TTOBENCH / "trains" / "CH_Stadler_FLIRT_TPF.json"),
         "--from-stop", "1", "--to-stop", "2", "--json", str(tmp_path / "t.json")], capsys)
    assert code == 0, err
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["length_m"] == pytest.approx(1840.0)


@pytest.mark.parametrize("args, fragment", [
    (["line", "--from-stop", "-1"], "is negative"),
    (["line", "--from-stop", "x"], "not an integer"),
    (["line", "--bogus"], "unrecognized arguments"),
    (["nope"], "invalid choice"),
])
def test_bad_arguments_exit_2(args, fragment, capsys):
    code, _, err = run_main(args, capsys)
    assert code == 2 and fragment in err and "Traceback" not in err


def test_the_entry_point_exits_2_on_a_bad_argument():
    out = subprocess.run([sys.executable, "-m", "metro_ato", "line", "--from-stop", "-1"],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "is negative" in out.stderr
    assert "Traceback" not in out.stderr
