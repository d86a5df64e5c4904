"""After a run: KPIs from the recording, the KPI table, `summary.json` and the plots."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from metro_ato.errors import MetroAtoError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

KPI_ROWS = (("arrival_time_error_s", "arrival time error", "s", 2),
            ("energy_kJ", "traction energy", "kJ", 0),
            ("reference_energy_kJ", "reference energy", "kJ", 0),
            ("energy_excess_pct", "energy above reference", "%", 2),
            ("electrical_drawn_kJ", "electrical energy drawn", "kJ", 0),
            ("regenerated_kJ", "regenerated (fed back)", "kJ", 0),
            ("auxiliary_kJ", "auxiliary energy", "kJ", 0),
            ("net_electrical_kJ", "net electrical energy", "kJ", 0),
            ("avg_jerk_mps3", "average jerk", "m/s^3", 4),
            ("avg_speed_error_mps", "average speed error", "m/s", 4),
            ("max_speed_error_mps", "max speed error", "m/s", 3),
            ("stop_error_m", "stop error", "m", 3),
            ("min_safety_margin_mps", "min margin to safety limit", "m/s", 3))


def kpi_table(kpis: dict[str, Any]) -> str:
    """The KPI table printed at the end of a run."""
    lines = [f"  {'KPI':<28}{'value':>14}  unit"]
    for key, label, unit, digits in KPI_ROWS:
        if key in kpis and kpis[key] is not None:
            lines.append(f"  {label:<28}{kpis[key]:>14.{digits}f}  {unit}")
    return "\n".join(lines)


def finish_run(scenario, args, info: dict[str, Any], mcap: Path, out: Path,
               versions: dict[str, str]) -> int:
    """KPIs from the recording, summary.json and the plots; the exit status."""
    from metro_ato.analysis.recorded_run import load_recorded_run
    from metro_ato.analysis.report import tracking_result

    outcome = info.get("outcome", "unknown")
    summary: dict[str, Any] = {"outcome": outcome, "scenario": scenario.as_dict(),
                               "isolation": info.get("isolation", {}),
                               "run": {k: v for k, v in info.items()
                                       if k not in ("plan", "isolation")},
                               "plan": info.get("plan", {}), "versions": versions,
                               "recording": str(mcap)}
    result = None
    if getattr(scenario, "service", False):
        return _finish_service(scenario, args, info, mcap, out, summary, outcome)
    if mcap.exists():
        try:
            run = load_recorded_run(str(mcap))
            summary["recording_counts"] = run.counts
            summary["recording_warnings"] = run.warnings
            if run.states.size and run.profile is not None:
                result = tracking_result(run)
                summary["kpis"] = result.summary()
                summary["steps_without_command"] = result.meta["steps_without_command"]
        except MetroAtoError as exc:
            summary["report_error"] = str(exc)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    if result is not None:
        print(kpi_table(summary["kpis"]))
        if not args.no_plots:
            from metro_ato.viz.track_plot import plot_tracking
            plot_tracking([result], str(out / "tracking.png"),
                          title=f"{scenario.controller} on a {scenario.method} profile "
                          f"({scenario.trip_time_s:g} s)", energy=True)
    rtf = info.get("real_time_factor")
    if rtf:
        print(f"  trip ran at {rtf:.1f}x real time ({info['trip_wall_s']:.2f} s wall)")
    return _close(outcome, mcap, out,
                  None if args.no_plots or result is None else out / "tracking.png")


def _finish_service(scenario, args, info, mcap: Path, out: Path, summary: dict[str, Any],
                    outcome: str) -> int:
    """summary.json, the station table and OUT/line.png of a line service."""
    from metro_ato.analysis.service_report import read_service, service_kpis, service_table
    rec = None
    if mcap.exists():
        try:
            rec = read_service(str(mcap))
            summary["service"] = service_kpis(rec)
        except MetroAtoError as exc:
            summary["report_error"] = str(exc)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    if "service" in summary and summary["service"]["legs_run"]:
        print(service_table(summary["service"]))
        if not args.no_plots:
            from metro_ato.viz.service_plot import plot_service
            plot_service(rec, str(out / "line.png"), title=f"{scenario.controller}, "
                         f"{summary['service']['legs']} legs")
    rtf = info.get("real_time_factor")
    if rtf:
        print(f"  service ran at {rtf:.1f}x real time ({info['trip_wall_s']:.2f} s wall, "
              f"{info['real_time_per_cpu_s']:.1f}x per CPU second; planned in the "
              f"{info['before_departure_wall_s']:.1f} s before the departure)")
    return _close(outcome, mcap, out, None if args.no_plots or rec is None else out / "line.png")


def _close(outcome: str, mcap: Path, out: Path, plotted: Path | None) -> int:
    """The closing line (the files written) and the exit code."""
    print(f"outcome: {outcome}; wrote {mcap}, {out / 'summary.json'}"
          + ("" if plotted is None else f", {plotted}"))
    if outcome == "interrupted":
        return EXIT_INTERRUPTED
    return EXIT_OK if outcome == "arrived" else EXIT_FAILED
