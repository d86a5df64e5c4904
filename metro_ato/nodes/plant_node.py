"""Delayed train plant node: the simulated train, the source of `/clock`.

Lockstep (rate 0, the default): after `train/depart` (and once it has the line, the train and a
profile) the plant publishes the state of step k with `/clock`, waits for the controller's
command for step k, applies it for one step (`TrainPlant.step`, Eq. 27-31) and publishes step
k + 1: deterministic and as fast as the graph allows. Real time (rate r > 0): a steady-clock
timer steps every dt / r seconds with the latest command received (held when one is late).
Steps start T_d before the departure, so the controller can send its first commands through
the transport delay (as `run_closed_loop` does). The trip ends when the train has stood still
for `dwell_s` after the reference's end, or `max_overrun_s` after it.

Command watchdog: a command lost on the way (injected faults, `faults.py`) is replaced by the
last one; once no fresh command has arrived for `watchdog_hold_s` of simulated time the plant
applies the safe brake (`watchdog_brake_mps2`) until commands return, and says so on
`train/events`. In lockstep a silent controller (dead, or its messages lost) is noticed after
`command_timeout_s` of wall time; the plant then steps on at real-time pace without it (the
world does not stop for a dead controller) and returns to lockstep when commands come back.
A train held by the watchdog brake has not arrived, however long it stands.

Repeated trips (a service): a `train/depart` after the end of a trip starts the next one on the
same interval from its first platform, with the profile then latched; `/clock` runs on across
trips, while `step` and `t_s` in `train/state` count from each departure. The plant keeps only
the current trip in memory (the recording holds them all).
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from metro_ato.control.base import ReferenceTable
from metro_ato.control.closed_loop import departure_lead_s
from metro_ato.errors import MetroAtoError
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox
from metro_ato.nodes.consistency import profile_mismatch
from metro_ato.nodes.contract import load_contract
from metro_ato.nodes.faults import declare_fault_parameters, make_injector
from metro_ato.nodes.messages import MessageError, RowCodec, clock_cdr, json_from_msg, json_msg
from metro_ato.nodes.qos import node_names, publisher, subscription, unmatched_readers
from metro_ato.nodes.runtime import run_node
from metro_ato.plant.train_plant import PlantParams, TrainPlant

NAME = "train_plant"
EMERGENCY_WATCHDOG = 1.0  # train/state `emergency`: the watchdog brake holds the train
EMERGENCY_ATP = 2.0       # the ATP's emergency brake (EBI supervision, plant/atp.py)


def _float_param(description: str, low: float, high: float, read_only: bool = True):
    return ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=[FloatingPointRange(from_value=low,
                                                                        to_value=high)])


class TrainPlantNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        self.declare_parameter("dt_s", 0.01, _float_param("plant and control step [s]", 0.001, 1.0))
        self.declare_parameter("delay_s", 0.8, _float_param("transport delay T_d [s]", 0.0, 10.0))
        self.declare_parameter("lag_s", 0.2, _float_param("actuator lag tau [s]", 0.0, 10.0))
        self.declare_parameter("mass_error_pct", 0.0, _float_param(
            "true minus nominal mass [%]", -50.0, 100.0))
        self.declare_parameter("resistance_error_pct", 0.0, _float_param(
            "true minus nominal resistance [%]", -100.0, 400.0))
        self.declare_parameter("speed_noise_std_mps", 0.0, _float_param(
            "speed measurement noise [m/s]", 0.0, 10.0))
        self.declare_parameter("seed", 1, ParameterDescriptor(
            description="seed of the noise", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        self.declare_parameter("rate", 0.0, _float_param(
            "0: lockstep as fast as possible; r > 0: r x real time", 0.0, 1000.0))
        self.declare_parameter("dwell_s", 2.0, _float_param("standstill that ends the trip [s]",
                                                            0.0, 600.0))
        self.declare_parameter("max_overrun_s", 60.0, _float_param(
            "the trip ends this long after the reference at the latest [s]", 0.0, 3600.0))
        self.declare_parameter("command_timeout_s", 1.0, _float_param(
            "lockstep: wall time the plant waits for a command before stepping without it [s]",
            0.001, 600.0))
        self.declare_parameter("watchdog_hold_s", 0.3, _float_param(
            "the last command is held this long without a fresh one, then the safe brake [s]",
            0.0, 10.0))
        self.declare_parameter("watchdog_brake_mps2", 1.0, _float_param(
            "deceleration the watchdog commands [m/s^2]", 0.1, 2.0))
        self.declare_parameter("departure_readers", "", ParameterDescriptor(
            description="comma-separated nodes whose readers of the plant's streams (train/state"
            ", /clock, as the topic contract lists them) must be matched before the departure, "
            "so that no reader misses the first steps (the launcher names the controller and "
            "the recorder)", read_only=True))
        self.declare_parameter("match_timeout_s", 10.0, _float_param(
            "how long the departure waits for those readers, then goes with a warning [s]",
            0.0, 600.0))
        declare_fault_parameters(self, "fault_command_", "train/command")
        p = {name: self.get_parameter(name).value for name in (
            "dt_s", "delay_s", "lag_s", "mass_error_pct", "resistance_error_pct",
            "speed_noise_std_mps")}
        self.params = PlantParams(**p)  # validated: a bad value is a clear MetroAtoError
        self._rate = float(self.get_parameter("rate").value)
        self._dwell_steps = max(1, int(round(self.get_parameter("dwell_s").value
                                             / self.params.dt_s)))
        self._state_pub = publisher(self, "train/state")
        self._state_codec = RowCodec("train/state")
        self._command_codec = RowCodec("train/command")
        self._status_pub = publisher(self, "train/status")
        self._events_pub = publisher(self, "train/events")
        self._command_timeout_s = float(self.get_parameter("command_timeout_s").value)
        self._hold_steps = int(round(self.get_parameter("watchdog_hold_s").value
                                     / self.params.dt_s))
        self._watchdog_brake = -float(self.get_parameter("watchdog_brake_mps2").value)
        self._command_faults = make_injector(self, "fault_command_", self.params.dt_s)
        self._fresh_k = 0            # step of the last command that arrived in time
        self._silent = False         # lockstep: the controller missed its timeout
        self._watchdog_braking = False
        self._step_wall_s = 0.0      # wall time the current step was published
        self.events: list[dict] = []
        self._clock_pub = publisher(self, "/clock")
        self.plant: TrainPlant | None = None
        self.profile = None
        self.departed = False
        self.finished = False
        self.trip = 0                # trips started
        self._clock_base_steps = 0   # /clock steps of the trips before this one
        self.outcome = "waiting"
        self.k = 0
        self.states: list[tuple] = []
        self.commands: list[float] = []
        self.rejected = 0
        self.stale_commands = 0      # --rate: commands older than the watchdog hold, ignored
        self._still = 0
        self._last_command = 0.0
        self._command_for_step: float | None = None
        self._scenario = ScenarioInbox(self, self._on_scenario)
        self._profiles = ProfileInbox(self, self._on_profile)
        self._depart_sub = subscription(self, "train/depart", self._on_depart)
        self._command_sub = subscription(self, "train/command", self._on_command, raw=True)
        self._timer = None
        wanted = set(node_names(str(self.get_parameter("departure_readers").value)))
        contract = load_contract()
        # (publisher, the nodes that must read it before the train moves)
        self._departure_readers = [
            (pub, sorted(wanted & set(contract[topic].subscribers)))
            for pub, topic in ((self._state_pub, "train/state"), (self._clock_pub, "/clock"))]
        self._wait_for_controller = "tracking_controller" in wanted
        self._controller_matched = False
        self._control_status_sub = subscription(self, "control/status", self._on_control_status)
        self._match_timeout_s = float(self.get_parameter("match_timeout_s").value)
        self._match_since: float | None = None
        self._match_timer = None
        self._late_readers: str | None = None
        self._publish_status("waiting", "waiting for line data, a profile and departure")

    # -- inputs -------------------------------------------------------------------------------
    def _on_scenario(self, vehicle, line) -> None:
        if self.departed and not self.finished:
            return  # the running trip keeps its train
        rng = np.random.default_rng(int(self.get_parameter("seed").value))
        self.plant = TrainPlant(vehicle, line, self.params, rng=rng)
        self._maybe_depart()

    def _on_profile(self, profile) -> None:
        if not self.departed or self.finished:
            self.profile = profile
            self._maybe_depart()

    def _on_depart(self, _msg) -> None:
        if self.finished:
            self._end_trip_bookkeeping()
        self._depart_requested = True
        self._maybe_depart()

    def _end_trip_bookkeeping(self) -> None:
        """Ready for the next trip: /clock continues after the last step of this one."""
        self._clock_base_steps += self.k + self._lead_steps + 1
        self.departed = self.finished = False
        self.states, self.commands = [], []
        self._still = 0
        self._silent = self._watchdog_braking = False
        self._command_for_step = None
        self._last_command = 0.0

    def _maybe_depart(self) -> None:
        if self.departed or not getattr(self, "_depart_requested", False):
            return
        if self.plant is None or self.profile is None:
            # Logged, not published: whether the profile or the departure comes first is a
            # race, and the recording of a lockstep run must not depend on it.
            self.get_logger().info("departure requested: waiting for "
                                   + ("line data" if self.plant is None else "a profile"))
            return
        mismatch = profile_mismatch(self.profile, self.plant.line)
        if mismatch is not None:  # no departure on a profile for another interval
            self._publish_status("waiting", f"departure refused: {mismatch}; waiting for a "
                                 "profile of this interval")
            return
        if not self._readers_ready():
            return
        dt = self.params.dt_s
        self.departed = True
        self.trip += 1
        self.wall_departed_s = time.perf_counter()
        self._lead_steps = int(round(departure_lead_s(self.params) / dt))
        self._t_end = ReferenceTable.from_profile(self.profile, dt).end_time_s
        overrun = float(self.get_parameter("max_overrun_s").value)
        self._n_max = int(math.ceil((self._t_end + overrun) / dt)) + 1 + self._lead_steps
        self.k = -self._lead_steps
        state = self.plant.reset(s0_m=float(self.profile.s_m[0]),
                                 v0_mps=float(self.profile.v_mps[0]),
                                 hold_s=self._lead_steps * dt)
        self._atp_seen = 0
        self._record(state)
        self.outcome = "running"
        self._publish_status("running", "departed", trip=self.trip, **{
            k: getattr(self.params, k) for k in ("dt_s", "delay_s", "lag_s", "mass_error_pct",
                                                 "resistance_error_pct", "speed_noise_std_mps")})
        self._fresh_k = self.k - 1
        if self._late_readers:
            self._event("readers-missing", self._late_readers)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self._rate > 0:
            self._timer = self.create_timer(dt / self._rate, self._on_tick, clock=steady)
        else:  # the lockstep command timeout; at real-time pace while the controller is silent
            self._timer = self.create_timer(min(dt, self._command_timeout_s / 2),
                                            self._on_watchdog_tick, clock=steady)
        self._publish_step()

    def _on_command(self, data: bytes) -> None:
        if not self.departed or self.finished:
            return
        try:
            row = self._command_codec.decode_cdr(data)
        except MessageError as exc:
            self.rejected += 1
            self.get_logger().error(f"ignored: {exc}")
            return
        step, a_cmd = int(row[0]), float(row[2])
        if self._rate > 0:  # real time: the newest command received is applied
            if step > self.k or step <= self._fresh_k:
                return  # from a future step, or older than the one held
            if self.k - step >= self._hold_steps:
                # Computed on a state older than the watchdog hold (a controller working
                # through a backlog, after a restart or a stall): not fresh, never applied.
                self.stale_commands += 1
                return
            if self._command_faults is None or not self._command_faults.lost_now():
                self._fresh(a_cmd, step)
                self._command_for_step = a_cmd
            return
        if step != self.k:
            return  # a stale or early command (lockstep answers the current step only)
        if self._command_faults is not None and self._command_faults.lost_now():
            self._advance(self._fallback_command())  # lost: the step goes on without it
            return
        self._fresh(a_cmd, step)
        self._advance(a_cmd)

    def _readers_ready(self) -> bool:
        """True once every required reader of the plant's streams is matched (or the wait timed
        out: then the train goes, and `train/events` says which reader will miss the start).
        The launcher's own view of the graph does not prove it: the match is made between the
        plant's writer and each reader, and another process's participant may come later."""
        missing = self.missing_readers()
        now = time.perf_counter()
        if self._match_since is None:
            self._match_since = now
        waited = now - self._match_since
        if missing and waited < self._match_timeout_s:
            if self._match_timer is None:  # look again every 20 ms
                self._match_timer = self.create_timer(
                    0.02, self._maybe_depart, clock=Clock(clock_type=ClockType.STEADY_TIME))
            return False
        if self._match_timer is not None:
            self.destroy_timer(self._match_timer)
            self._match_timer = None
        self._match_since = None
        self._late_readers = (f"departed after {waited:.1f} s without " + "; ".join(missing)
                              + ": they miss the start of the trip") if missing else None
        return True

    def missing_readers(self) -> list[str]:
        """'topic: node' of each required reader the plant's writers have not matched yet,
        and the controller's writer until it reports its own readers matched."""
        missing = []
        for pub, nodes in self._departure_readers:
            missing += unmatched_readers(self, pub, nodes)
        if self._wait_for_controller and not self._controller_matched:
            missing.append("/train/command: the controller has not reported its readers "
                           "matched (control/status)")
        return missing

    def _on_control_status(self, msg) -> None:
        try:
            status = json_from_msg("control/status", msg)
        except MessageError as exc:
            self.rejected += 1
            self.get_logger().error(f"ignored: {exc}")
            return
        self._controller_matched = bool(status.get("command_readers_matched", False))
        self._maybe_depart()

    # -- watchdog -----------------------------------------------------------------------------
    def _fresh(self, a_cmd: float, step: int) -> None:
        self._last_command, self._fresh_k = a_cmd, step
        if self._silent or self._watchdog_braking:
            self._silent = self._watchdog_braking = False
            self._event("commands-resumed", "commands arrive again: the controller drives")

    def _fallback_command(self) -> float:
        """The command of a step without a fresh one: hold, then the safe brake."""
        if self.k - self._fresh_k < self._hold_steps:
            return self._last_command
        if not self._watchdog_braking:
            self._watchdog_braking = True
            self._event("watchdog-brake", f"no command for {self.k - self._fresh_k} steps: "
                        f"safe brake {self._watchdog_brake:g} m/s^2")
        return min(self._last_command, self._watchdog_brake)

    def _on_watchdog_tick(self) -> None:
        """Lockstep: step without the controller once it has been silent too long."""
        if self.finished:
            return
        waited = time.perf_counter() - self._step_wall_s
        if waited < (self.params.dt_s if self._silent else self._command_timeout_s):
            return
        if not self._silent:
            self._silent = True
            self._event("controller-silent", f"no command for step {self.k} within "
                        f"{self._command_timeout_s:g} s: stepping at real-time pace without it")
        self._advance(self._fallback_command())

    def _report_atp(self) -> None:
        for event in self.plant.atp_events[self._atp_seen:]:
            self._event("atp-emergency-brake", (
                f"true speed {event.v_mps:.3f} m/s could reach {event.peak_bound_mps:.3f} m/s "
                f"against the EBI {event.supervised_mps:.3f} m/s ahead: emergency brake to "
                "standstill"))
        self._atp_seen = len(self.plant.atp_events)

    def _event(self, kind: str, message: str) -> None:
        st = self.plant.state
        event = {"event": kind, "message": message, "step": self.k,
                 "t_s": round(self.k * self.params.dt_s, 6), "s_m": st.s_m, "v_mps": st.v_mps}
        self.events.append(event)
        self.get_logger().warning(f"{kind}: {message}")
        self._events_pub.publish(json_msg(event))

    def _on_tick(self) -> None:
        """Real time: catch up with the wall clock (a late tick takes several steps, each with
        the latest command), so the pace holds even when ticks are late."""
        due = int((time.perf_counter() - self.wall_departed_s) * self._rate / self.params.dt_s)
        while not self.finished and self.k + self._lead_steps < due:
            command = self._command_for_step
            self._advance(self._fallback_command() if command is None else command)
            self._command_for_step = None

    # -- stepping -----------------------------------------------------------------------------
    def _advance(self, a_cmd: float) -> None:
        v_before = self.plant.state.v_mps
        self.commands.append(a_cmd)
        state = self.plant.step(a_cmd)
        self._record(state)
        if len(self.plant.atp_events) > self._atp_seen:
            self._report_atp()
        t = self.k * self.params.dt_s
        self.k += 1
        if (self.k > 0 and t >= self._t_end and v_before <= 0.0 and state.v_mps <= 0.0
                and not self._watchdog_braking):
            self._still += 1
        elif self.k > 0:
            self._still = 0
        if self._still >= self._dwell_steps:
            self._finish("arrived", f"stopped at {state.s_m:.3f} m")
        elif self.k >= self._n_max:
            self._finish("overrun", f"no standstill {self._n_max * self.params.dt_s:.0f} s "
                         "after departure")
        self._publish_step()

    def _record(self, state) -> None:
        self.states.append(tuple(state))

    def _publish_step(self) -> None:
        st = self.plant.state
        dt = self.params.dt_s
        t = self.k * dt
        sim_ns = int(round((self._clock_base_steps + self.k + self._lead_steps) * dt * 1e9))
        self._step_wall_s = time.perf_counter()
        # Serialized here (struct) and published raw: building message objects cost more than
        # the plant and the controller together.
        self._clock_pub.publish(clock_cdr(sim_ns))
        self._state_pub.publish(self._state_codec.encode_cdr((
            self.k, t, st.s_m, st.v_mps, st.a_mps2, st.traction_n, st.braking_n,
            st.actuator_mps2, st.s_measured_m, st.v_measured_mps,
            EMERGENCY_ATP if self.plant.emergency_braking
            else EMERGENCY_WATCHDOG if self._watchdog_braking else 0.0)))

    def _finish(self, outcome: str, message: str) -> None:
        self.finished = True
        self.wall_finished_s = time.perf_counter()
        self.outcome = outcome
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        st = self.plant.state
        extra = {}
        if self._command_faults is not None:
            extra["command_faults"] = self._command_faults.counts()
        if self.stale_commands:
            extra["stale_commands"] = self.stale_commands
        self._publish_status(outcome, message, t_s=self.k * self.params.dt_s, s_m=st.s_m,
                             trip=self.trip, events=len(self.events), **extra)

    def _publish_status(self, state: str, message: str, **extra) -> None:
        self._status_pub.publish(json_msg({"state": state, "message": message, **extra}))


def main(args: list[str] | None = None) -> int:
    return run_node(TrainPlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
