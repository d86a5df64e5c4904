#!/usr/bin/env python3
"""Run the metro_ato node graph for one trip (see `--help` and README "Running the graph")."""
from metro_ato.launch.run import main

if __name__ == "__main__":
    raise SystemExit(main())
