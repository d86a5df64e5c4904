"""Delayed train plant node: the simulated train, the source of `/clock`.

Lockstep (rate 0, the default): after `train/depart` (and once it has the line, the train and a
profile) the plant publishes the state of step k with `/clock`, waits for the controller's
command for step k, applies it for one step (`TrainPlant.step`, Eq. 27-31) and publishes step
k + 1: deterministic and as fast as the graph allows. Real time (rate r > 0): a steady-clock
timer steps every dt / r seconds with the latest command received (held when one is late).
Steps start T_d before the departure, so the controller can send its first commands through
the transport delay (as `run_closed_loop` does). The trip ends when the train has stood still
for `dwell_s` after the reference's end, or `max_overrun_s` after it.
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
from metro_ato.errors import MetroAtoError
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox
from metro_ato.nodes.messages import MessageError, RowCodec, clock_cdr, json_msg
from metro_ato.nodes.qos import publisher, subscription
from metro_ato.nodes.runtime import run_node
from metro_ato.plant.train_plant import PlantParams, TrainPlant

NAME = "train_plant"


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
        self._clock_pub = publisher(self, "/clock")
        self.plant: TrainPlant | None = None
        self.profile = None
        self.departed = False
        self.finished = False
        self.outcome = "waiting"
        self.k = 0
        self.states: list[tuple] = []
        self.commands: list[float] = []
        self.rejected = 0
        self._still = 0
        self._last_command = 0.0
        self._command_for_step: float | None = None
        self._scenario = ScenarioInbox(self, self._on_scenario)
        self._profiles = ProfileInbox(self, self._on_profile)
        self._depart_sub = subscription(self, "train/depart", self._on_depart)
        self._command_sub = subscription(self, "train/command", self._on_command, raw=True)
        self._timer = None
        self._publish_status("waiting", "waiting for line data, a profile and departure")

    # -- inputs -------------------------------------------------------------------------------
    def _on_scenario(self, vehicle, line) -> None:
        if self.departed:
            return  # the running trip keeps its train
        rng = np.random.default_rng(int(self.get_parameter("seed").value))
        self.plant = TrainPlant(vehicle, line, self.params, rng=rng)
        self._maybe_depart()

    def _on_profile(self, profile) -> None:
        if not self.departed:
            self.profile = profile
            self._maybe_depart()

    def _on_depart(self, _msg) -> None:
        self._depart_requested = True
        self._maybe_depart()

    def _maybe_depart(self) -> None:
        if self.departed or not getattr(self, "_depart_requested", False):
            return
        if self.plant is None or self.profile is None:
            # Logged, not published: whether the profile or the departure comes first is a
            # race, and the recording of a lockstep run must not depend on it.
            self.get_logger().info("departure requested: waiting for "
                                   + ("line data" if self.plant is None else "a profile"))
            return
        dt = self.params.dt_s
        self.departed = True
        self.wall_departed_s = time.perf_counter()
        self._lead_steps = int(round(self.params.delay_s / dt))
        self._t_end = ReferenceTable.from_profile(self.profile, dt).end_time_s
        overrun = float(self.get_parameter("max_overrun_s").value)
        self._n_max = int(math.ceil((self._t_end + overrun) / dt)) + 1 + self._lead_steps
        self.k = -self._lead_steps
        state = self.plant.reset(s0_m=float(self.profile.s_m[0]),
                                 v0_mps=float(self.profile.v_mps[0]))
        self._record(state)
        self.outcome = "running"
        self._publish_status("running", "departed", **{
            k: getattr(self.params, k) for k in ("dt_s", "delay_s", "lag_s", "mass_error_pct",
                                                 "resistance_error_pct", "speed_noise_std_mps")})
        if self._rate > 0:
            period = dt / self._rate
            self._timer = self.create_timer(period, self._on_tick,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))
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
        if step != self.k:
            return  # a stale or early command (lockstep answers the current step only)
        self._last_command = a_cmd
        if self._rate > 0:
            self._command_for_step = a_cmd
            return
        self._advance(a_cmd)

    def _on_tick(self) -> None:
        """Real time: catch up with the wall clock (a late tick takes several steps, each with
        the latest command), so the pace holds even when ticks are late."""
        due = int((time.perf_counter() - self.wall_departed_s) * self._rate / self.params.dt_s)
        while not self.finished and self.k + self._lead_steps < due:
            command = self._command_for_step
            self._advance(self._last_command if command is None else command)
            self._command_for_step = None

    # -- stepping -----------------------------------------------------------------------------
    def _advance(self, a_cmd: float) -> None:
        v_before = self.plant.state.v_mps
        self.commands.append(a_cmd)
        state = self.plant.step(a_cmd)
        self._record(state)
        t = self.k * self.params.dt_s
        self.k += 1
        if self.k > 0 and t >= self._t_end and v_before <= 0.0 and state.v_mps <= 0.0:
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
        sim_ns = int(round((self.k + self._lead_steps) * dt * 1e9))
        # Serialized here (struct) and published raw: building message objects cost more than
        # the plant and the controller together.
        self._clock_pub.publish(clock_cdr(sim_ns))
        self._state_pub.publish(self._state_codec.encode_cdr((
            self.k, t, st.s_m, st.v_mps, st.a_mps2, st.traction_n, st.braking_n,
            st.actuator_mps2, st.s_measured_m, st.v_measured_mps, 0.0)))

    def _finish(self, outcome: str, message: str) -> None:
        self.finished = True
        self.wall_finished_s = time.perf_counter()
        self.outcome = outcome
        if self._timer is not None:
            self._timer.cancel()
        st = self.plant.state
        self._publish_status(outcome, message, t_s=self.k * self.params.dt_s, s_m=st.s_m)

    def _publish_status(self, state: str, message: str, **extra) -> None:
        self._status_pub.publish(json_msg({"state": state, "message": message, **extra}))


def main(args: list[str] | None = None) -> int:
    return run_node(TrainPlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
