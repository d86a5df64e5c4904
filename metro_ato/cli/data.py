"""`data`: list the lines and trains bundled with the package, by the names --line/--train take."""
from __future__ import annotations

import argparse

from metro_ato.cli.common import write_json
from metro_ato.io import load_line, load_train
from metro_ato.io.catalog import TTOBENCH_DIR, bundled_lines, bundled_trains
from metro_ato.units import mps_to_kmh

HELP = "list the bundled lines and trains (names for --line and --train)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `data`."""
    parser.add_argument("--json", metavar="OUT", help="write the list as JSON")


def run(args: argparse.Namespace) -> int:
    """List the bundled lines and trains; 0."""
    lines, trains = [], []
    for name, path in bundled_lines().items():
        line = load_line(name)
        lines.append({"name": name, "file": str(path), "stops": len(line.stations),
                      "length_m": line.length_m})
    for name, path in bundled_trains().items():
        train = load_train(name)
        trains.append({"name": name, "file": str(path), "mass_t": train.mass_kg / 1e3,
                       "max_speed_kmh": mps_to_kmh(train.max_speed_mps),
                       "length_m": train.length_m})
    print("lines (--line NAME)")
    for row in lines:
        print(f"  {row['name']:<40} {row['stops']:>3} stops  {row['length_m'] / 1e3:7.3f} km")
    print("trains (--train NAME)")
    for row in trains:
        length = f"{row['length_m']:.0f} m" if row["length_m"] else "length unknown"
        print(f"  {row['name']:<40} {row['mass_t']:6.1f} t  {row['max_speed_kmh']:4.0f} km/h  "
              f"{length}")
    print(f"TTOBench data (BSD-2-Clause, nuorail/ttobench): {TTOBENCH_DIR} (LICENSE, SOURCE.txt)")
    if args.json:
        write_json(args.json, {"lines": lines, "trains": trains})
        print(f"wrote {args.json}")
    return 0
