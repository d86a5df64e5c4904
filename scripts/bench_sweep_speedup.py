"""The sweep engines' 2-worker speed-up alone: rounds of bench_sweep.py's throughput part.

    python scripts/bench_sweep_speedup.py [--rounds 2]   # writes the sweep-speedup section

240 closed-loop points of msg_config/sweeps/robustness_mc.yaml (a shared reference), each of
the four configurations (local pool and Dask LocalCluster, 1 and 2 workers) per round; the
speed-up is the best 1-worker wall over the best 2-worker wall.
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_sweep  # noqa: E402
from benchmarks_md import write_section  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as folder:
        runs, _ = bench_sweep.throughput(60, args.rounds, Path(folder))
    lines = [f"## Sweeps: 2-worker speed-up ({datetime.date.today()})", "",
             f"`.venv/bin/python scripts/bench_sweep_speedup.py --rounds {args.rounds}`; load "
             f"average {load_start:.1f} at the start, {os.getloadavg()[0]:.1f} at the end.", "",
             "| engine | 1 worker, walls [s] | 2 workers, walls [s] | speed-up (best / best) "
             "| points per worker CPU s, 1 / 2 workers |", "|---|---|---|---|---|"]
    for engine in ("local", "dask-local"):
        one, two = runs[(engine, 1)], runs[(engine, 2)]
        best1, best2 = min(r["wall_s"] for r in one), min(r["wall_s"] for r in two)
        rate = [max(r["points"] / r["worker_cpu_s"] for r in rs) for rs in (one, two)]
        walls = [", ".join(f"{r['wall_s']:.1f}" for r in rs) for rs in (one, two)]
        lines.append(f"| {engine} | {walls[0]} | {walls[1]} | {best1 / best2:.2f}x | "
                     f"{rate[0]:.2f} / {rate[1]:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    write_section("sweep-speedup", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
