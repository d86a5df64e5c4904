"""SIGKILL a sweep half-way (the whole process group: the sweep and its pool), run it again:
no finished row is lost, re-run or duplicated, and the final table is an uninterrupted run's
(the session's `small_run`)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from metro_ato.cli.main import main
from metro_ato.sweep.params import TIMING_COLUMNS
from metro_ato.sweep.store import read_rows
from tests.conftest import REPO

KILL_AFTER_ROWS = 6
TIMEOUT_S = 120.0


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def test_killed_sweep_resumes_to_the_uninterrupted_table(small_run, tmp_path, capsys):
    spec, whole = small_run
    out = tmp_path / "killed"
    reference = read_rows(whole).to_pylist()
    assert len(reference) == 20

    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "metro_ato", "sweep", str(spec), "--out",
                             str(out), "--workers", "2"], cwd=REPO, env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "sweep.json").exists() and len(read_rows(out)) >= KILL_AFTER_ROWS:
                break
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    assert list((out / "journal").glob("*.arrows")), "the journal of the killed run"
    kept = read_rows(out).to_pylist()
    assert KILL_AFTER_ROWS <= len(kept) < 20, "killed half-way"

    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    captured = capsys.readouterr()
    assert f"20 points: {len(kept)} already done, {20 - len(kept)} run (0 failed)" in \
        captured.out
    assert captured.err == ""  # no progress bar without a terminal
    final = read_rows(out).to_pylist()
    assert [r["point"] for r in final] == list(range(20))
    assert len({r["point_id"] for r in final}) == 20
    by_id = {r["point_id"]: r for r in final}
    assert all(by_id[r["point_id"]] == r for r in kept)  # kept rows, timing too: not re-run
    assert _strip(final) == _strip(reference)
    assert not list((out / "journal").glob("*.arrows"))  # all in results.parquet now
