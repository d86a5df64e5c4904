#!/usr/bin/env python3
"""KPIs and plots of a recorded run from the MCAP file alone (a line service: per station
and per section, and its time-distance plot).

Usage: report.py RUN.mcap [--json OUT] [--plot OUT.png]
"""
import argparse
import json
import sys
import warnings

from metro_ato.errors import MetroAtoError


def _is_service(path: str) -> bool:
    """Whether the recording holds a line service's timetable."""
    from metro_ato.recording.reader import RecordingReader
    try:
        counts = RecordingReader(path).summary().counts
    except (MetroAtoError, OSError):
        return False
    return any(topic.endswith("plan/journey") and n for topic, n in counts.items())


def _service_report(args) -> int:
    """Per station and per section KPIs of a line service (analysis/service_report.py)."""
    from metro_ato.analysis.service_report import read_service, service_kpis, service_table
    try:
        rec = read_service(args.recording)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kpis = service_kpis(rec)
    print(f"{args.recording}: line service, {kpis['legs_run']} of {kpis['legs']} legs run"
          + ("" if rec.arrived else " (no arrival at the end recorded: partial service)"))
    print(service_table(kpis))
    if args.json and not _write_json(args.json, kpis):
        return 2
    if args.plot:
        from metro_ato.viz.service_plot import plot_service
        plot_service(rec, args.plot, title=args.recording)
    return 0


def _write_json(path: str, doc: dict) -> bool:
    """Write `doc` to `path`; False (with one error line) when the path is unusable."""
    from metro_ato.cli.common import prepare_output
    try:
        out = prepare_output(path)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return False
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
    return True


def main() -> int:
    p = argparse.ArgumentParser(prog="report.py", description=__doc__.splitlines()[0])
    p.add_argument("recording")
    p.add_argument("--json", metavar="OUT")
    p.add_argument("--plot", metavar="OUT.png")
    args = p.parse_args()
    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.analysis.report import tracking_result
    from metro_ato.launch.summary import kpi_table
    if _is_service(args.recording):
        return _service_report(args)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = load_recorded_run(args.recording)
        for w in run.warnings:
            print(f"warning: {w}", file=sys.stderr)
        result = tracking_result(run)
    except MetroAtoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kpis = result.summary()
    arrived = any(s.get("state") == "arrived" for s in run.train_status)
    print(f"{args.recording}: {result.controller}, "
          + ("arrived" if arrived else "no arrival recorded (partial trip)")
          + (", truncated recording" if run.truncated else ""))
    print(kpi_table(kpis))
    if args.json and not _write_json(args.json, {"truncated": run.truncated,
                                                 "warnings": run.warnings,
                                                 "counts": run.counts, **kpis}):
        return 2
    if args.plot:
        from metro_ato.viz.track_plot import plot_tracking
        plot_tracking([result], args.plot, title=args.recording, energy=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
