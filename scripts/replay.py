#!/usr/bin/env python3
"""Replay a recorded run (like `ros2 bag play --clock`), or `--rerun` its plan through a live
controller and plant. See `--help`."""
from metro_ato.launch.replay import main

if __name__ == "__main__":
    raise SystemExit(main())
