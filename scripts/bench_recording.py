#!/usr/bin/env python3
"""Benchmark of metro_ato.recording on a 10 ms control-loop stream (state + command + clock).

Prints write and read throughput (messages/s), bytes per message per compression, the chunk
sizing, and what a SIGKILL of a recorder writing 500 msg/s loses (measured in subprocesses);
writes the figures into BENCHMARKS.md between `<!-- recording:begin -->` and
`<!-- recording:end -->`.

    .venv/bin/python scripts/bench_recording.py [--steps 20000] [--kills 3] [--no-write]
"""
from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from metro_ato.recording import (
    QosSpec,
    Rosbag2McapWriter,
    TruncatedRecordingWarning,
    read_recording,
    summarize_recording,
)
from metro_ato.recording.writer import DEFAULT_CHUNK_SIZE_BYTES, DEFAULT_MAX_CHUNK_AGE_S

from benchmarks_md import write_section as write_benchmarks_md

REPO = Path(__file__).resolve().parents[1]
STEP_NS = 10_000_000
TOPICS = {"/clock": ("rosgraph_msgs/msg/Clock", QosSpec("best_effort", "volatile", 1)),
          "/train/state": ("std_msgs/msg/Float64MultiArray", QosSpec(depth=1)),
          "/train/command": ("std_msgs/msg/Float64MultiArray", QosSpec(depth=1))}


def step_messages(step: int) -> list[tuple[str, bytes]]:
    """One control step: /clock, the train state (8 labelled values), the command (4)."""
    t_s = step * 0.01
    state = Float64MultiArray()
    state.layout.dim = [MultiArrayDimension(
        label="t_s,s_m,v_mps,a_mps2,traction_n,braking_n,mode,step", size=8, stride=8)]
    state.data = [t_s, 12.0 * t_s, 16.4, 0.12, 1.8e5, 0.0, 1.0, float(step)]
    command = Float64MultiArray()
    command.layout.dim = [MultiArrayDimension(label="step,t_s,force_n,mode", size=4, stride=4)]
    command.data = [float(step), t_s, 1.75e5, 1.0]
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = divmod(step * STEP_NS, 1_000_000_000)
    return [("/clock", serialize_message(clock)), ("/train/state", serialize_message(state)),
            ("/train/command", serialize_message(command))]


def open_writer(path: Path, **options) -> Rosbag2McapWriter:
    writer = Rosbag2McapWriter(path, overwrite=True, **options)
    for topic, (type_name, qos) in TOPICS.items():
        writer.add_topic(topic, type_name, qos)
    return writer


def median_of(repeats: int, run) -> tuple[float, object]:
    """Median wall time of `repeats` runs of run() (the machine is shared), and the last result."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), result


def bench_write(path: Path, stream: list[list[tuple[str, bytes]]], repeats: int,
                **options) -> dict:
    def run() -> Rosbag2McapWriter:
        writer = open_writer(path, **options)
        for step, messages in enumerate(stream):
            for topic, data in messages:
                writer.write(topic, data, step * STEP_NS + 150_000, step * STEP_NS)
        writer.close()
        return writer

    elapsed, writer = median_of(repeats, run)
    count = writer.message_count
    return {"messages": count, "write_msgs_per_s": count / elapsed,
            "bytes_per_msg": path.stat().st_size / count, "chunks": writer.chunk_count}


def bench_read(path: Path, repeats: int) -> dict:
    read_s, count = median_of(repeats, lambda: sum(1 for _ in read_recording(path)))
    raw_s, raw_count = median_of(repeats, lambda: sum(
        1 for _ in read_recording(path, decode=False)))
    assert raw_count == count
    start = time.perf_counter()
    summary = summarize_recording(path)
    summary_s = time.perf_counter() - start
    assert summary.message_count == count
    from rosbags.highlevel import AnyReader
    start = time.perf_counter()
    with AnyReader([path]) as reader:
        rosbags_count = sum(1 for c, _, raw in reader.messages()
                            if reader.deserialize(raw, c.msgtype) is not None)
    rosbags_s = time.perf_counter() - start
    assert rosbags_count == count
    return {"read_msgs_per_s": count / read_s, "raw_read_msgs_per_s": count / raw_s,
            "summary_ms": summary_s * 1e3,
            "rosbags_msgs_per_s": count / rosbags_s}


def chunk_record_bytes_per_msg(stream: list[list[tuple[str, bytes]]]) -> float:
    """Uncompressed chunk content per message (what chunk_size_bytes counts)."""
    sizes = [len(data) + 31 for messages in stream[:1000] for _, data in messages]
    return float(np.mean(sizes))


def memory_growth(path: Path, small: int, large: int) -> dict:
    """Python memory the writer holds after `small` and after `large` messages (tracemalloc):
    what a long run (a 1-hour shuttle service) accumulates per message."""
    import tracemalloc
    payloads = step_messages(7)
    tracemalloc.start()
    writer = open_writer(path)
    held = {}
    for index in range(large):
        topic, data = payloads[index % 3]
        writer.write(topic, data, index * 3_333_333)
        if index + 1 in (small, large):
            held[index + 1] = tracemalloc.get_traced_memory()[0]
    chunks = writer.chunk_count
    writer.close()
    tracemalloc.stop()
    growth = (held[large] - held[small]) / (large - small)
    return {"small": small, "large": large, "held_small_kib": held[small] / 1024,
            "held_large_kib": held[large] / 1024, "bytes_per_msg": growth,
            "bytes_per_chunk": (held[large] - held[small]) / max(chunks, 1), "chunks": chunks}


def kill_child(path: str, rate: float) -> None:
    """Subprocess: write the stream at `rate` msg/s, print `written durable` per message."""
    writer = open_writer(Path(path))
    period, next_time, step = 1.0 / rate, time.perf_counter(), 0
    while True:
        for topic, data in step_messages(step):
            next_time += period
            delay = next_time - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            writer.write(topic, data, step * STEP_NS)
            print(writer.message_count, writer.durable_message_count, flush=True)
        step += 1


def measure_sigkill(rate: float, kill_after_s: float, directory: Path, index: int) -> dict:
    path = directory / f"killed{index}.mcap"
    child = subprocess.Popen([sys.executable, __file__, "--kill-child", str(path), str(rate)],
                             stdout=subprocess.PIPE, text=True)
    written = 0
    started = None
    for line in child.stdout:
        written = int(line.split()[0])
        started = started or time.perf_counter()
        if time.perf_counter() - started >= kill_after_s:
            child.send_signal(signal.SIGKILL)
            break
    rest, _ = child.communicate(timeout=30)
    lines = [ln for ln in rest.splitlines() if ln.strip()]
    if lines:
        written = int(lines[-1].split()[0])
    summary = summarize_recording(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedRecordingWarning)   # expected here
        readable = sum(1 for _ in read_recording(path)) if summary.truncated else -1
    lost = written - readable
    return {"killed_after_s": kill_after_s, "written": written, "readable": readable,
            "lost": lost, "lost_s": lost / rate, "truncated": summary.truncated}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="control steps (3 msgs each)")
    parser.add_argument("--kills", type=int, default=3, help="SIGKILL trials at 500 msg/s")
    parser.add_argument("--seed", type=int, default=1, help="seed of the kill times")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs (median reported)")
    parser.add_argument("--no-write", action="store_true", help="do not update BENCHMARKS.md")
    parser.add_argument("--kill-child", nargs=2, metavar=("PATH", "RATE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.kill_child:
        kill_child(args.kill_child[0], float(args.kill_child[1]))
        return 0
    rng = np.random.default_rng(args.seed)
    stream = [step_messages(step) for step in range(args.steps)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for compression in ("zstd", "lz4", "none"):
            path = directory / f"run_{compression}.mcap"
            result = bench_write(path, stream, args.repeats, compression=compression)
            result.update(bench_read(path, args.repeats))
            rows.append((compression, result))
            print(f"{compression:5s} write {result['write_msgs_per_s']:7.0f} msg/s  read+decode "
                  f"{result['read_msgs_per_s']:6.0f}  raw read {result['raw_read_msgs_per_s']:6.0f}"
                  f"  rosbags {result['rosbags_msgs_per_s']:6.0f} msg/s  "
                  f"{result['bytes_per_msg']:5.1f} B/msg  {result['chunks']} chunks  "
                  f"summary {result['summary_ms']:.1f} ms")
        per_msg = chunk_record_bytes_per_msg(stream)
        per_chunk = DEFAULT_CHUNK_SIZE_BYTES / per_msg
        print(f"chunk content {per_msg:.1f} B/msg -> {per_chunk:.0f} msgs per "
              f"{DEFAULT_CHUNK_SIZE_BYTES // 1024} KiB chunk ({per_chunk / 500:.2f} s at 500 msg/s)")
        memory = memory_growth(directory / "long.mcap", 20_000, 200_000)
        print(f"memory held after {memory['small']} msgs: {memory['held_small_kib']:.0f} KiB, "
              f"after {memory['large']}: {memory['held_large_kib']:.0f} KiB "
              f"({memory['bytes_per_msg']:.2f} B/msg, {memory['chunks']} chunks)")
        kills = [measure_sigkill(500.0, float(rng.uniform(2.0, 4.0)), directory, i)
                 for i in range(args.kills)]
        for k in kills:
            print(f"SIGKILL after {k['killed_after_s']:.2f} s at 500 msg/s: written {k['written']}, "
                  f"readable {k['readable']}, lost {k['lost']} ({k['lost_s']:.2f} s), "
                  f"truncated={k['truncated']}")
    if not args.no_write:
        write_section(rows, per_msg, per_chunk, memory, kills, args)
    return 0


def write_section(rows, per_msg, per_chunk, memory, kills, args) -> None:
    lines = ["## Recording (metro_ato.recording)", "",
             f"`.venv/bin/python scripts/bench_recording.py --steps {args.steps} --kills "
             f"{args.kills} --seed {args.seed} --repeats {args.repeats}` (median of the "
             f"repeats) on {platform.machine()} / Python {platform.python_version()} "
             f"(2 shared cores, load average {os.getloadavg()[0]:.1f} at the end), "
             f"{time.strftime('%Y-%m-%d %H:%M')}. Stream: a 10 ms control loop, per step "
             "`/clock` (rosgraph_msgs/Clock), `/train/state` (Float64MultiArray, 8 labelled values) "
             f"and `/train/command` (4 values): {rows[0][1]['messages']} messages, pre-serialized. "
             "Write = `Rosbag2McapWriter.write` + close; read+decode = `read_recording` with "
             "mcap_ros2 decoding; raw read = `read_recording(decode=False)` (what a replayer "
             "needs); rosbags = `AnyReader` read + deserialize, for reference.", "",
             "| compression | write msg/s | read+decode msg/s | raw read msg/s | rosbags msg/s "
             "| bytes/msg | chunks |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for name, r in rows:
        lines.append(f"| {name} | {r['write_msgs_per_s']:.0f} | {r['read_msgs_per_s']:.0f} | "
                     f"{r['raw_read_msgs_per_s']:.0f} | {r['rosbags_msgs_per_s']:.0f} | "
                     f"{r['bytes_per_msg']:.1f} | {r['chunks']} |")
    hourly = ", ".join(f"{name} {r['bytes_per_msg'] * 300 * 3600 / 1e6:.0f} MB" for name, r in rows)
    lines += ["", f"File size per simulated hour of this stream (3 topics at 100 Hz = 300 msg/s): "
              f"{hourly}.", "",
              f"Chunk sizing: {per_msg:.1f} bytes of chunk records per message, so the default "
              f"{DEFAULT_CHUNK_SIZE_BYTES // 1024} KiB chunk closes every {per_chunk:.0f} messages "
              f"({per_chunk / 500:.2f} s at 500 msg/s); a chunk is also closed when its first "
              f"message is {DEFAULT_MAX_CHUNK_AGE_S:.0f} s old.", "",
              f"Memory (tracemalloc) held by a writer after {memory['small']} messages: "
              f"{memory['held_small_kib']:.0f} KiB; after {memory['large']}: "
              f"{memory['held_large_kib']:.0f} KiB, i.e. {memory['bytes_per_msg']:.2f} bytes per "
              f"message ({memory['bytes_per_chunk']:.0f} bytes per chunk: the chunk index kept for "
              "the summary). At 300 msg/s of simulated time, one simulated hour adds "
              f"{memory['bytes_per_msg'] * 300 * 3600 / 1024:.0f} KiB.", "",
              "SIGKILL of a subprocess writing 500 msg/s (defaults), then `read_recording`:", "",
              "| killed after s | written | readable | lost | lost s |", "|---:|---:|---:|---:|---:|"]
    for k in kills:
        lines.append(f"| {k['killed_after_s']:.2f} | {k['written']} | {k['readable']} | "
                     f"{k['lost']} | {k['lost_s']:.2f} |")
    write_benchmarks_md("recording", "\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
