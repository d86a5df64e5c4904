"""`sweep`: run a study (docs/SWEEPS.md): every point of a spec, on a local process pool or
on Dask, each row written as it finishes; run again, it does only what is missing."""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from metro_ato.cli.common import positive_float, positive_int

HELP = "run a study of many plan/track points from a spec (process pool or Dask, resumable)"
_ADDRESS = re.compile(r"^[a-z][a-z0-9+]*://\S+$")


def _address(text: str) -> str:
    if not _ADDRESS.match(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected a scheduler "
                                         "address such as tcp://HOST:8786")
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m metro_ato sweep`."""
    parser.add_argument("spec", metavar="SPEC.yaml", help="the study (msg_config/sweeps/ has "
                        "examples)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="results folder (results.parquet); the same spec resumes there")
    parser.add_argument("--workers", type=positive_int, metavar="N",
                        help="worker processes of the local pool or LocalCluster (default: "
                        "the CPUs this process may use)")
    parser.add_argument("--engine", choices=("local", "dask-local"), default="local",
                        help="local: a process pool (default); dask-local: a Dask LocalCluster")
    parser.add_argument("--scheduler", type=_address, metavar="tcp://HOST:8786",
                        help="run on the Dask cluster of this scheduler")
    parser.add_argument("--connect-timeout", type=positive_float, default=10.0, metavar="S",
                        help="seconds to wait for the scheduler and a worker (default 10)")
    parser.add_argument("--csv", action="store_true", help="also write DIR/results.csv")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run the points whose row holds an error again")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


def run(args: argparse.Namespace) -> int:
    """Run or resume the study of a sweep spec; the exit status."""
    from metro_ato.errors import MetroAtoError  # noqa: PLC0415 (the sweep imports are heavy)
    from metro_ato.sweep.driver import describe, run_sweep, show_progress  # noqa: PLC0415
    from metro_ato.sweep.engines import make_engine  # noqa: PLC0415
    from metro_ato.sweep.expand import expand  # noqa: PLC0415
    from metro_ato.sweep.spec import load_spec  # noqa: PLC0415
    from metro_ato.sweep.store import check_out_dir, missing_points  # noqa: PLC0415

    if args.scheduler and (args.workers or args.engine != "local"):
        raise MetroAtoError("--scheduler runs on that cluster's workers: --workers and "
                            "--engine are for a pool or LocalCluster started here")
    spec = load_spec(args.spec)
    points = expand(spec)
    out = Path(args.out)
    check_out_dir(out, spec)
    engine = make_engine(args.engine, args.workers, args.scheduler, args.connect_timeout)
    if missing_points(out, spec.run, (p.point_id for p in points), args.retry_failed):
        engine.start()  # (a finished study has nothing to run: no engine)
    try:
        outcome = run_sweep(spec, points, out, engine,
                            spec_text=Path(args.spec).read_text(encoding="utf-8"),
                            progress=show_progress(args.quiet), retry_failed=args.retry_failed,
                            csv=args.csv)
    except KeyboardInterrupt:
        print(f"interrupted: the finished rows are in {out}; run the same command again to "
              "finish", file=sys.stderr)
        return 130
    finally:
        engine.close()
    if not args.quiet:
        print(describe(outcome, engine.name, engine.workers))
        if outcome.failed_total:
            print(f"{outcome.failed_total} point(s) failed: their rows hold the error "
                  f"(`python -m metro_ato sweep-report {out}` lists them; --retry-failed "
                  "runs them again)")
    return 1 if outcome.failed_total else 0
