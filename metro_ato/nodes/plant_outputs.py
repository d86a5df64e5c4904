"""What the plant node publishes: each step's `train/state` and `/clock`, `train/status` and
`train/events`.

The two 100 Hz topics are serialized here (struct) and published raw: building message
objects cost more than the plant and the controller together. `/clock` counts on across the
trips of a service; `step` and `t_s` in `train/state` count from each departure.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from rclpy.node import Node

from metro_ato.nodes.messages import RowCodec, clock_cdr, json_msg
from metro_ato.nodes.qos import publisher, raw_publish
from metro_ato.plant.trip import PlantTrip


@dataclass
class TripTimes:
    """Wall and process CPU time (every thread) at the current trip's departure and end."""
    wall_departed_s: float = 0.0
    wall_finished_s: float = 0.0
    cpu_departed_s: float = 0.0
    cpu_finished_s: float = 0.0

    def depart(self) -> None:
        self.wall_departed_s, self.cpu_departed_s = time.perf_counter(), time.process_time()

    def finish(self) -> None:
        self.wall_finished_s, self.cpu_finished_s = time.perf_counter(), time.process_time()

    @property
    def trip_wall_s(self) -> float | None:
        """The trip's wall time, None before it has finished."""
        return self.wall_finished_s - self.wall_departed_s if self.wall_finished_s else None


class PlantOutputs:
    """The plant node's writers; `events` keeps every event published."""

    def __init__(self, node: Node, run_id: str, dt_s: float) -> None:
        self._node, self._run_id, self._dt_s = node, run_id, dt_s
        self._pubs = {t: publisher(node, t) for t in ("train/state", "/clock", "train/status",
                                                       "train/events")}
        self._publish_clock = raw_publish(self._pubs["/clock"])
        self._publish_state = raw_publish(self._pubs["train/state"])
        self._state_codec = RowCodec("train/state", run_id=run_id)
        self.events: list[dict] = []

    @property
    def stream_writers(self) -> dict:
        """{topic: writer} of the streams whose readers the departure waits for."""
        return {t: self._pubs[t] for t in ("train/state", "/clock")}

    def step(self, trip: PlantTrip, clock_steps: int) -> None:
        """`/clock` at `clock_steps` of the run, then the trip's state at its step k."""
        dt = self._dt_s
        st = trip.plant.state
        self._publish_clock(clock_cdr(int(round(clock_steps * dt * 1e9))))
        self._publish_state(self._state_codec.encode_cdr((
            trip.k, trip.k * dt, st.s_m, st.v_mps, st.a_mps2, st.traction_n, st.braking_n,
            st.actuator_mps2, st.s_measured_m, st.v_measured_mps, float(trip.emergency))))

    def status(self, state: str, message: str, **extra) -> None:
        """A `train/status` report."""
        self._pubs["train/status"].publish(json_msg({"state": state, "message": message,
                                                     **extra}, self._run_id))

    def event(self, kind: str, message: str, step: int, state, fields: dict | None) -> None:
        """A `train/events` event at `step` with the train's `state` (None: no train yet),
        logged as a warning."""
        event = {"event": kind, "message": message, "step": step,
                 "t_s": round(step * self._dt_s, 6),
                 "s_m": state.s_m if state else None, "v_mps": state.v_mps if state else None,
                 **(fields or {})}
        self.events.append(event)
        self._node.get_logger().warning(f"{kind}: {message}")
        self._pubs["train/events"].publish(json_msg(event, self._run_id))

    def finished(self, trip: PlantTrip, trip_number: int, **extra) -> None:
        """The end-of-trip status: the outcome, where the train stopped, and `extra` (the
        plant node's counts of faults and foreign messages)."""
        st = trip.plant.state
        message = (f"stopped at {st.s_m:.3f} m" if trip.outcome == "arrived" else
                   f"no standstill {trip.max_overrun_s:.0f} s after the reference")
        self.status(trip.outcome, message, t_s=trip.k * self._dt_s, s_m=st.s_m,
                    trip=trip_number, events=len(self.events), **extra)
