"""`--processes`: every node in its own Python process, started with `--ros-args`.

Each node gets its parameters from one generated parameter file (`OUT/params.yaml`, keys
`/**/<node>`), the namespace by `-r __ns:=...` and the domain by ROS_DOMAIN_ID. The launcher
keeps an in-process `Launcher` node to wait for the matches, send the departure and watch the
status; at the end (or on Ctrl-C) it sends SIGINT to every child, which finishes its work (the
recorder its MCAP file) and exits; a child that does not exit in time is killed.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import yaml

from metro_ato.launch.scenario import Scenario, node_parameters
from metro_ato.nodes.parameters import NODES

STOP_TIMEOUT_S = 20.0


class _Quoted(str):
    """A string parameter value, written double-quoted: the ROS params parser types an
    unquoted scalar by its look, so a run id such as 95750565239581e5 became a double."""


class _ParamsDumper(yaml.SafeDumper):
    pass


_ParamsDumper.add_representer(
    _Quoted, lambda dumper, value: dumper.represent_scalar("tag:yaml.org,2002:str", value,
                                                           style='"'))


def _quoted(value):
    if isinstance(value, str):
        return _Quoted(value)
    if isinstance(value, list):
        return [_quoted(v) for v in value]
    return value


def write_params_file(scenario: Scenario, output_mcap: str | None, path: Path) -> Path:
    """Write every node's parameters for `scenario` into one ROS params file (string values
    double-quoted, so that they stay strings)."""
    params = node_parameters(scenario, output_mcap)
    doc = {f"/**/{name}": {"ros__parameters": {k: _quoted(v) for k, v in values.items()}}
           for name, values in params.items()}
    path.write_text(yaml.dump(doc, Dumper=_ParamsDumper, sort_keys=False))
    return path


def start_nodes(scenario: Scenario, output_mcap: str | None, params_file: Path,
                domain: int, log_dir: Path) -> dict[str, subprocess.Popen]:
    """Start every node of the scenario in its own process; {node: process}."""
    return {name: start_node(name, params_file, domain, log_dir / f"{name}.log",
                             scenario.namespace)
            for name in NODES if name != "recorder" or output_mcap is not None}


def start_node(name: str, params_file: Path, domain: int, log_path: Path,
               namespace: str = "") -> subprocess.Popen:
    """Node `name` (a key of NODES) in its own process and session, output to `log_path`;
    also how a fault drill restarts a killed node."""
    module = NODES[name].module
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}"]
    with open(log_path, "w") as log:
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)


def stop_nodes(children: dict[str, subprocess.Popen]) -> dict[str, int]:
    """SIGINT to all (the recorder last, so it records everything the others send), then wait."""
    order = [n for n in children if n != "recorder"] + [n for n in children if n == "recorder"]
    codes = {}
    for name in order:
        proc = children[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            codes[name] = proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            codes[name] = proc.wait()
    return codes


def dead_children(children: dict[str, subprocess.Popen]) -> list[str]:
    """'node (exit N)' of each child process that has ended."""
    return [f"{name} (exit {p.returncode})" for name, p in children.items()
            if p.poll() is not None]
