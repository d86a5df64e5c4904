"""`--foxglove`: the options and the start of a run's or a replay's Foxglove view (metro_ato/view).

The server starts before any node (a port in use is bad input: exit 2, nothing started) and
stops after the run. `--foxglove-wait` holds the run (or the replay) until a client has
subscribed, so a viewer sees the trip from its first step. Imports no rclpy.
"""
from __future__ import annotations

import argparse

from metro_ato.cli.common import float_in, int_in
from metro_ato.view.topics import contract_suffix

LAYOUT = "msg_config/foxglove_layout.json"  # metro_ato/view/layout.py writes it
# Plant steps served per wall second by default: a lockstep run goes as fast as the machine
# allows, and each step served costs it (BENCHMARKS.md, Live view); a paced run waits between
# steps anyway, and gets every step up to --rate 2 at 10 ms.
LOCKSTEP_MAX_STEP_HZ = 50.0
PACED_MAX_STEP_HZ = 200.0


def default_max_step_hz(paced: bool) -> float:
    """The default of --foxglove-max-hz for a paced run (--rate) or a lockstep one."""
    return PACED_MAX_STEP_HZ if paced else LOCKSTEP_MAX_STEP_HZ


def add_foxglove_options(p: argparse.ArgumentParser) -> None:
    """The --foxglove options of run_ato.py and replay.py."""
    g = p.add_argument_group("live view: a Foxglove WebSocket server (docs/NODES.md, Live view)")
    g.add_argument("--foxglove", action="store_true",
                   help="serve the run to Foxglove or Lichtblick (open connection "
                   "ws://localhost:PORT, import the layout " + LAYOUT + ")")
    g.add_argument("--foxglove-port", type=int_in(0, 65535), default=8765, metavar="PORT",
                   help="TCP port of the server (default 8765; 0: any free port, printed)")
    g.add_argument("--foxglove-host", default="127.0.0.1", metavar="ADDRESS",
                   help="address the server binds (default 127.0.0.1: this machine only; "
                   "0.0.0.0 opens it to every network the machine is on)")
    g.add_argument("--foxglove-max-hz", type=float_in(0.0, 100000.0), default=None,
                   metavar="HZ", help=f"plant steps served per wall second at most (default "
                   f"{LOCKSTEP_MAX_STEP_HZ:g} in lockstep or at --max, {PACED_MAX_STEP_HZ:g} at "
                   "--rate: every step up to --rate 2; 0: every step); the recording keeps all")
    g.add_argument("--foxglove-wait", action="store_true",
                   help="start the trip (or the replay) only once a client has subscribed")


def contract_topics(namespace: str) -> list:
    """The contract's topics under `namespace`, as the server forwards them."""
    from metro_ato.nodes.contract import load_contract
    from metro_ato.view.server import ServedTopic
    topics = []
    for spec in load_contract().values():
        name = spec.name if spec.name.startswith("/") else f"{namespace.rstrip('/')}/{spec.name}"
        history = spec.qos.depth if spec.qos.durability == "transient_local" else 0
        topics.append(ServedTopic(name, spec.type_name, history))
    return topics


def recording_topics(path: str) -> tuple[list, str]:
    """(the recording's topics as the server forwards them, their namespace)."""
    from metro_ato.recording import RecordingReader
    from metro_ato.view.server import ServedTopic
    summary = RecordingReader(path).summary()
    topics, namespace = [], ""
    for name, info in sorted(summary.topics.items()):
        latched = [q for q in info.offered_qos if q.durability == "transient_local"]
        topics.append(ServedTopic(name, info.type_name, max((q.depth for q in latched),
                                                            default=0)))
        if contract_suffix(name) == "train/state":
            namespace = name[: -len("/train/state")]
    return topics, namespace


def start_view(args: argparse.Namespace, topics: list, namespace: str, paced: bool):
    """The running FoxgloveView of `--foxglove` (None without it) for a `paced` run or a
    lockstep one; MetroAtoError when it cannot serve (the port is in use, the address is not
    this machine's)."""
    if not args.foxglove:
        return None
    from metro_ato.view.layout import layout_path
    from metro_ato.view.server import FoxgloveView
    max_hz = args.foxglove_max_hz
    view = FoxgloveView(topics, namespace, host=args.foxglove_host, port=args.foxglove_port,
                        max_step_hz=default_max_step_hz(paced) if max_hz is None else max_hz)
    print(f"foxglove: serving on {view.url} (Foxglove or Lichtblick: open connection, "
          f"Foxglove WebSocket; layout {layout_path()})", flush=True)
    return view


def wait_for_client(view, args: argparse.Namespace) -> bool:
    """`--foxglove-wait`: block until a client subscribed (False: interrupted)."""
    if view is None or not args.foxglove_wait:
        return True
    from metro_ato.nodes.runtime import StopRequest
    print("foxglove: waiting for a client to subscribe (--foxglove-wait; Ctrl-C gives up)",
          flush=True)
    with StopRequest() as stop:
        return view.wait_for_client(None, lambda: bool(stop))


def view_summary(view) -> dict:
    """What summary.json says about the view."""
    return {"url": view.url, "forwarded": view.forwarded, "view_messages": view.view_messages,
            "failure": view.failure}
