"""Every node parameter once: name, type (of its default), range or choices, description, the
core field it sets and the launcher's scenario field that feeds it.

Imports no rclpy. From this table come the nodes' declarations (`nodes/declare.py`), the
launcher's `Scenario` and its option ranges (`launch/scenario.py`, `launch/options.py`), the
parameter files `msg_config/<node>.yaml` and the parameter tables of docs/NODES.md
(`render_params_file`, `render_markdown_table`; tests/nodes/test_parameter_table.py fails when a
file drifts from the table).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from metro_ato.control.registry import CONTROLLERS
from metro_ato.model.energy import OBJECTIVES
from metro_ato.planning.api import METHODS
from metro_ato.planning.problem import SPEED_LIMIT_KINDS

SEED_MAX = 2**31 - 1
RUN_ID_HELP = ("this run's id: messages of another run are ignored and reported "
               "('' = accept any, for a node started by hand)")


@dataclass(frozen=True)
class Parameter:
    """One ROS parameter of a node; its type is the type of `default`."""
    name: str
    default: bool | int | float | str
    description: str
    low: float | None = None       # inclusive range of a number (exclusive low: strict_low)
    high: float | None = None
    choices: tuple[str, ...] = ()  # the allowed strings
    sets: str = ""                 # the core field or call it configures
    scenario: str = ""             # the launcher's Scenario field that sets it ('' = none)
    read_only: bool = True
    dynamic_typing: bool = False   # checked by the node itself (line server)
    strict_low: bool = False       # the core rejects `low` itself (ROS ranges are inclusive)

    @property
    def type(self) -> type:
        return type(self.default)

    def allowed(self) -> str:
        """What the parameter accepts, for docs and messages."""
        if self.choices:
            return " | ".join(self.choices)
        if self.low is not None and self.high is not None:
            low, high = ((int(self.low), int(self.high)) if self.type is int
                         else (f"{self.low:g}", f"{self.high:g}"))
            return f"{'(' if self.strict_low else '['}{low}, {high}]"
        return {bool: "true | false", str: "text"}.get(self.type, self.type.__name__)


@dataclass(frozen=True)
class NodeSpec:
    """A node of the graph: its module, class, whether it runs on sim time, its parameters."""
    name: str
    module: str
    class_name: str
    summary: str
    sim_time: bool
    parameters: tuple[Parameter, ...]

    def parameter(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)


def _run_id() -> Parameter:
    return Parameter("run_id", "", RUN_ID_HELP, sets="nodes.identity.accepts")


def _faults(prefix: str, link: str, scenario: str, seed: int) -> tuple[Parameter, ...]:
    sets = "nodes.faults.LinkFaults"
    return (
        Parameter(f"{prefix}drop_rate", 0.0, f"fault injection: probability that a {link} "
                  "message is lost", 0.0, 0.99, sets=sets + ".drop_rate",
                  scenario=f"{scenario}_drop_rate"),
        Parameter(f"{prefix}spike_rate", 0.0, f"fault injection: probability per {link} "
                  "message that a delay spike starts", 0.0, 0.99, sets=sets + ".spike_rate",
                  scenario=f"{scenario}_spike_rate"),
        Parameter(f"{prefix}spike_s", 0.0, f"fault injection: duration of a {link} delay "
                  "spike [s]", 0.0, 60.0, sets=sets + ".spike_s",
                  scenario=f"{scenario}_spike_s"),
        Parameter(f"{prefix}seed", seed, f"fault injection: seed of the {link} faults", 0,
                  SEED_MAX, sets="nodes.faults.LinkFaultInjector(seed)"),
    )


def _service_planning() -> tuple[Parameter, ...]:
    sets = "service.planner.ServicePlanner"
    return (
        Parameter("service", False, "a line service: plan the journey over stops "
                  "from_stop..to_stop (or journey_file), publish plan/journey and "
                  "plan/sections, re-plan on the train's events", sets=sets,
                  scenario="service"),
        Parameter("from_stop", 0, "service: first stop of the journey (track index)", 0,
                  100_000, sets="journey.timetable.plain_journey(from_stop)",
                  scenario="from_stop"),
        Parameter("to_stop", -1, "service: last stop of the journey; -1: the last of the "
                  "track", -1, 100_000, sets="journey.timetable.plain_journey(to_stop)",
                  scenario="to_stop"),
        Parameter("station_dwell_s", 30.0, "service: least dwell at every intermediate stop "
                  "[s]", 0.0, 600.0, sets="journey.timetable.plain_journey(dwell_s)",
                  scenario="station_dwell_s"),
        Parameter("supplement_pct", 8.0, "service: running-time supplement over the fastest "
                  "run [%]", 0.0, 200.0, sets="journey.timetable.plain_journey(supplement)",
                  scenario="supplement_pct"),
        Parameter("journey_file", "", "service: a journey id or file (its timing points; "
                  "'' = a plain timetable from the stops)", sets="io.journey.load_journey",
                  scenario="journey_file"),
        Parameter("round_trip", False, "service: turn round at the terminus and run back",
                  sets="service.schedule.service_schedule(round_trip)",
                  scenario="round_trip"),
        Parameter("trips", 1, "service: round trips with round_trip (1 without)", 1, 50,
                  sets="service.schedule.service_schedule(trips)", scenario="trips"),
        Parameter("layover_s", 120.0, "service: layover at a terminus before the next "
                  "journey [s]", 0.0, 3600.0, sets="service.schedule.service_schedule"
                  "(layover_s)", scenario="layover_s"),
        _replanning(),
    )


def _replanning() -> Parameter:
    """One switch for both sides: the planner re-plans, the plant's lockstep waits for it."""
    return Parameter("replanning", True, "service: re-plan a moved departure (event "
                     "departure-moved) and a train off its plan; in lockstep the departure "
                     "waits for its re-plan", sets="service.planner.ServicePlanner.replan, "
                     "service.line_trip.LineTrip(awaits_replans)", scenario="replanning")


def _service_plant() -> tuple[Parameter, ...]:
    sets = "service.line_trip.LineTrip(extensions)"
    return (
        Parameter("service", False, "a line service: run the legs of plan/journey with the "
                  "sections of plan/sections, dwell at every station", sets="service.line_trip"
                  ".LineTrip", scenario="service"),
        Parameter("dwell_extensions", "", "service: injected dwell extensions, "
                  "'STOP:SECONDS,...' (STOP: the service's departure number, 0 = the first "
                  "stop)", sets=sets, scenario="dwell_extensions"),
        Parameter("random_extension_share", 0.0, "service: share of the departures whose "
                  "dwell is extended at random (seeded by `seed`)", 0.0, 1.0, sets=sets,
                  scenario="random_extension_share"),
        Parameter("random_extension_max_s", 30.0, "service: largest random dwell extension "
                  "[s] (uniform in (0, this])", 0.0, 600.0, sets=sets,
                  scenario="random_extension_max_s"),
        _replanning(),
        Parameter("replan_threshold_s", 1.0, "service: a departure this far off its section's "
                  "plan is moved (event departure-moved) [s]", 0.0, 600.0,
                  sets="service.line_trip.LineTrip(replan_threshold_s)",
                  scenario="replan_threshold_s"),
        Parameter("replan_wait_s", 30.0, "service, lockstep: wall time a moved departure waits "
                  "for its re-plan, then goes on the section it has [s]", 0.0, 3600.0,
                  sets="nodes.pacing.Pacer(replan_wait_s)"),
    )


def _delay_lag(whose: str, sets: str) -> tuple[Parameter, ...]:
    return (
        Parameter("dt_s", 0.01, f"{whose} step [s]", 0.001, 1.0, sets=f"{sets}.dt_s",
                  scenario="dt_s"),
        Parameter("delay_s", 0.8, f"{'nominal ' if whose == 'control' else ''}transport "
                  "delay T_d [s]", 0.0, 10.0, sets=f"{sets}.delay_s", scenario="delay_s"),
        Parameter("lag_s", 0.2, f"{'nominal ' if whose == 'control' else ''}actuator lag "
                  "tau [s]", 0.0, 10.0, sets=f"{sets}.lag_s", scenario="lag_s",
                  strict_low=whose == "control"),
    )


NODES: dict[str, NodeSpec] = {spec.name: spec for spec in (
    NodeSpec("recorder", "metro_ato.nodes.recorder", "Recorder",
             "a rosbag2-style MCAP file of every contract topic", True, (
                 Parameter("output", "", "MCAP file to write (must not exist)",
                           sets="recording.Rosbag2McapWriter(path)"),
                 Parameter("chunk_size_bytes", 48 * 1024, "MCAP chunk size: at most one "
                           "chunk is lost on SIGKILL", 1024, 2**30,
                           sets="recording.Rosbag2McapWriter(chunk_size_bytes)"),
                 _run_id())),
    NodeSpec("line_data_server", "metro_ato.nodes.line_server", "LineDataServer",
             "the line, the train and the safety limits, latched", True, (
                 Parameter("line_file", "", "bundled line name or line file (project YAML, "
                           "TTOBench track JSON); '' = qingdao", sets="io.load_interval(line)",
                           scenario="line_file", read_only=False, dynamic_typing=True),
                 Parameter("train_file", "", "bundled train name or train file; '' = qingdao",
                           sets="io.load_train(train)", scenario="train_file",
                           read_only=False, dynamic_typing=True),
                 Parameter("from_stop", 0, "index of the departure stop", 0, 100_000,
                           sets="io.load_interval(from_stop)", scenario="from_stop",
                           read_only=False, dynamic_typing=True),
                 Parameter("to_stop", -1, "index of the arrival stop; -1: from_stop + 1", -1,
                           100_000, sets="io.load_interval(to_stop)", scenario="to_stop",
                           read_only=False, dynamic_typing=True),
                 Parameter("regenerative_braking", True, "TTOBench trains: include the "
                           "regenerative brake", sets="io.load_train(regenerative_braking)",
                           scenario="regenerative_braking", read_only=False,
                           dynamic_typing=True),
                 Parameter("receptivity", -1.0, "share of the regenerated energy the supply "
                           "absorbs, in [0, 1]; -1: the train file's",
                           sets="model.energy.with_supply(receptivity)", scenario="receptivity",
                           read_only=False, dynamic_typing=True),
                 Parameter("auxiliary_power_kw", -1.0, "auxiliary power (HVAC, lighting) "
                           "[kW] >= 0; -1: the train file's",
                           sets="model.energy.with_supply(auxiliary_power_kw)",
                           scenario="auxiliary_power_kw", read_only=False, dynamic_typing=True),
                 Parameter("whole_line", False, "serve the whole line with all its stations "
                           "(a line service) instead of the interval from_stop..to_stop",
                           sets="io.load_line", scenario="service"),
                 _run_id())),
    NodeSpec("profile_planner", "metro_ato.nodes.planner_node", "ProfilePlanner",
             "the reference profile, planned in a worker thread", True, (
                 Parameter("method", "rr-abc", "planning method", choices=tuple(METHODS),
                           sets="planning.plan(method)", scenario="method", read_only=False),
                 Parameter("trip_time_s", 147.0, "planned running time of the interval [s]",
                           1.0, 100_000.0, sets="PlanningProblem.trip_time_s",
                           scenario="trip_time_s", read_only=False),
                 Parameter("seed", 1, "seed of the planner's random generator", 1, SEED_MAX,
                           sets="planning.plan(rng)", scenario="seed", read_only=False),
                 Parameter("budget", 0, "fitness evaluations (0: the method's default)", 0,
                           10_000_000, sets="planning.plan(budget)", scenario="budget",
                           read_only=False),
                 Parameter("objective", "traction", "what the plan minimises: the traction "
                           "work at the wheel (the paper's) or the net electrical energy",
                           choices=OBJECTIVES, sets="PlanningProblem.objective",
                           scenario="objective", read_only=False),
                 Parameter("speed_limit", "safety", "limit to plan under",
                           choices=tuple(SPEED_LIMIT_KINDS), sets="PlanningProblem.speed_limit",
                           scenario="speed_limit", read_only=False),
                 Parameter("traction_share", 1.0, "share of the traction envelope the plan may "
                           "use (tracking headroom)", 0.5, 1.0,
                           sets="PlanningProblem.traction_share", scenario="traction_share",
                           read_only=False),
                 Parameter("cell_traction_share", True, "single trips: plan for tracking, as "
                           "track --trip-time does: at most the train's cell-consistent traction "
                           "share (every planning cell inside the envelope) and the comfort "
                           "headroom (average jerk), as far as the trip time allows",
                           sets="planning.headroom.plan_for_tracking", read_only=False),
                 Parameter("braking_share", 0.9, "share of the braking envelope the plan may "
                           "use (tracking headroom)", 0.5, 1.0,
                           sets="PlanningProblem.braking_share", scenario="braking_share",
                           read_only=False),
                 Parameter("speed_margin_mps", 0.2, "the plan stays this far under the speed "
                           "limit [m/s]", 0.0, 5.0, sets="PlanningProblem.speed_margin_mps",
                           scenario="speed_margin_mps", read_only=False),
                 *_service_planning(),
                 _run_id())),
    NodeSpec("tracking_controller", "metro_ato.nodes.controller_node",
             "TrackingControllerNode", "one command per plant step, supervised", True, (
                 Parameter("controller", "atsmc-dob", "tracking controller",
                           choices=tuple(CONTROLLERS), sets="control.make_controller(name)",
                           scenario="controller"),
                 *_delay_lag("control", "control.make_controller"),
                 Parameter("state_timeout_s", 0.3, "the safe command once the latest "
                           "measurement is older than this [s]", 0.0, 10.0,
                           sets="control.supervision.Supervisor(stale_steps)",
                           scenario="state_timeout_s"),
                 Parameter("service", False, "a line service: track the sections of "
                           "plan/sections leg by leg, hold the train at every station",
                           sets="service.closed_loop.switch_section", scenario="service"),
                 Parameter("command_readers", "", "comma-separated nodes whose readers of "
                           "train/command must be matched (and, for the plant, its writer of "
                           "train/state) before control/status reports "
                           "command_readers_matched (the launcher names the plant and the "
                           "recorder)", sets="nodes.qos.unmatched_peers"),
                 *_faults("fault_state_", "train/state", "state", 7),
                 _run_id())),
    NodeSpec("train_plant", "metro_ato.nodes.plant_node", "TrainPlantNode",
             "the simulated train and /clock, stepped in lockstep or at a rate", False, (
                 *_delay_lag("plant", "PlantParams"),
                 Parameter("mass_error_pct", 0.0, "true minus nominal mass [%]", -50.0, 100.0,
                           sets="PlantParams.mass_error_pct", scenario="mass_error_pct"),
                 Parameter("resistance_error_pct", 0.0, "true minus nominal resistance [%]",
                           -100.0, 400.0, sets="PlantParams.resistance_error_pct",
                           scenario="resistance_error_pct"),
                 Parameter("speed_noise_std_mps", 0.0, "speed measurement noise [m/s]", 0.0,
                           10.0, sets="PlantParams.speed_noise_std_mps",
                           scenario="speed_noise_std_mps"),
                 Parameter("seed", 1, "seed of the noise", 0, SEED_MAX,
                           sets="TrainPlant(rng)", scenario="seed"),
                 Parameter("rate", 0.0, "0: lockstep as fast as possible; r > 0: r x real "
                           "time", 0.0, 1000.0, sets="nodes.pacing.Pacer (rate)",
                           scenario="rate"),
                 Parameter("dwell_s", 2.0, "standstill that ends the trip [s]", 0.0, 600.0,
                           sets="plant.trip.PlantTrip.dwell_s"),
                 Parameter("max_overrun_s", 60.0, "the trip ends this long after the "
                           "reference at the latest [s]", 0.0, 3600.0,
                           sets="plant.trip.PlantTrip.max_overrun_s",
                           scenario="max_overrun_s"),
                 Parameter("command_timeout_s", 1.0, "lockstep: wall time the plant waits for "
                           "a command before stepping without it [s]", 0.001, 600.0,
                           sets="nodes.pacing.Pacer (lockstep)",
                           scenario="command_timeout_s"),
                 Parameter("watchdog_hold_s", 0.3, "the last command is held this long "
                           "without a fresh one, then the safe brake [s]", 0.0, 10.0,
                           sets="plant.trip.PlantTrip.watchdog_hold_s",
                           scenario="watchdog_hold_s"),
                 Parameter("watchdog_brake_mps2", 1.0, "deceleration the watchdog commands "
                           "[m/s^2]", 0.1, 2.0, sets="plant.trip.PlantTrip.watchdog_brake_mps2"),
                 Parameter("departure_readers", "", "comma-separated nodes whose readers of "
                           "the plant's streams (train/state, /clock) must be matched, on both "
                           "sides, before the departure (the launcher names the controller "
                           "and the recorder)", sets="nodes.departure.DepartureGate"),
                 Parameter("match_timeout_s", 10.0, "how long the departure waits for those "
                           "readers, then goes with a warning [s]", 0.0, 600.0,
                           sets="nodes.plant_node (departure)"),
                 *_faults("fault_command_", "train/command", "command", 8),
                 *_service_plant(),
                 _run_id())),
)}


def defaults(node: str) -> dict[str, Any]:
    """{parameter: default} of `node`."""
    return {p.name: p.default for p in NODES[node].parameters}


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"' if value == "" or ":" in value else value
    return repr(value)


def render_params_file(node: str) -> str:
    """The text of msg_config/<node>.yaml: every parameter at its default, described."""
    spec = NODES[node]
    lines = [f"# Default parameters of {node} ({spec.module}): {spec.summary}.",
             "# Generated from metro_ato/nodes/parameters.py by scripts/write_node_docs.py.",
             f"/**/{node}:", "  ros__parameters:"]
    for p in spec.parameters:
        entry = f"    {p.name}: {_yaml_value(p.default)}"
        lines.append(f"{entry:<40} # {p.allowed()}: {p.description}")
    if spec.sim_time:
        lines.append(f"{'    use_sim_time: true':<40} # the plant's /clock")
    return "\n".join(lines) + "\n"


def render_markdown_table(node: str) -> str:
    """The parameter table of `node` for docs/NODES.md."""
    rows = ["| parameter | default | allowed | sets | description |", "|---|---|---|---|---|"]
    for p in NODES[node].parameters:
        allowed = p.allowed().replace("|", "\\|")   # a choice list inside a table cell
        rows.append(f"| `{p.name}` | `{_yaml_value(p.default)}` | {allowed} | "
                    f"`{p.sets}` | {p.description} |")
    return "\n".join(rows)
