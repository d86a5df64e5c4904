"""Delayed train plant node: the simulated train (`plant/trip.py`) and the source of `/clock`.

After `train/depart`, once it has the line, the train, a profile of this interval and every
named reader matched (`departure.py`), the plant publishes step k's state with `/clock` and
steps on the controller's commands: in lockstep (rate 0) each command for step k makes step
k + 1 at once; at a rate r > 0 a timer steps at r x real time (`pacing.py`). A command lost
(injected faults) or never sent leaves the step to the trip's command watchdog. A line service
(`service_plant.py`, `service/line_trip.py`) runs the legs of the `plan/journey` timetable
with the sections of `plan/sections`. A `train/depart` after the end of a trip starts the
next; `/clock` runs on across trips and legs, `step` and `t_s` count from each departure.
Messages of another run are ignored (`guard.py`).
"""
from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from metro_ato.control.base import ReferenceTable
from metro_ato.nodes.consistency import departure_blocker
from metro_ato.nodes.declare import declare_parameters
from metro_ato.nodes.departure import SERVICE_TRACKING, DepartureGate
from metro_ato.nodes.faults import make_injector
from metro_ato.nodes.guard import InputGuard
from metro_ato.nodes.identity import check_run_id
from metro_ato.nodes.inbox import ProfileInbox, ScenarioInbox
from metro_ato.nodes.messages import RowCodec, json_from_msg
from metro_ato.nodes.pacing import Pacer
from metro_ato.nodes.plant_outputs import PlantOutputs, TripTimes
from metro_ato.nodes.qos import subscription
from metro_ato.nodes.runtime import run_node
from metro_ato.nodes.service_plant import ServicePlant
from metro_ato.plant.train_plant import PlantParams, TrainPlant
from metro_ato.plant.trip import PlantTrip

NAME = "train_plant"
_PLANT_FIELDS = ("dt_s", "delay_s", "lag_s", "mass_error_pct", "resistance_error_pct",
                 "speed_noise_std_mps")


class TrainPlantNode(Node):
    """The plant of one train; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        self.settings = declare_parameters(self, NAME)
        self.run_id = check_run_id(self.settings["run_id"])
        self.params = PlantParams(**{k: self.settings[k] for k in _PLANT_FIELDS})
        self.guard = InputGuard(self, self._event)
        self.plant: TrainPlant | None = None
        self.trip: PlantTrip | None = None
        self.profile = None
        self.trips = 0                # trips started
        self.pacer: Pacer | None = None
        self._clock_base_steps = 0    # /clock steps of the trips before this one
        self._depart_requested = False
        self.times = TripTimes()
        self._command_faults = make_injector(self, "fault_command_", self.params.dt_s)
        self._command_codec = RowCodec("train/command", run_id=self.run_id)
        self.outputs = PlantOutputs(self, self.run_id, self.params.dt_s)
        self.scenario_inbox = ScenarioInbox(self, self._on_scenario, self.guard, self.run_id)
        self.profile_inbox = ProfileInbox(self, self._on_profile, self.guard, self.run_id)
        # its inputs are subscribed in every graph (the contract's), used in a line service
        self.service = ServicePlant(self, self.settings, self.params, self._maybe_depart)
        self.serves_line = bool(self.settings["service"])
        self._inputs = [subscription(self, "train/depart", self._on_depart),
                        subscription(self, "train/command", self._on_command, raw=True)]
        self._gate = DepartureGate(self, self.outputs.stream_writers,
                                   self._inputs[1], self.settings["departure_readers"],
                                   self.settings["match_timeout_s"], self.guard, self.run_id,
                                   self._maybe_depart)
        self.outputs.status("waiting", "waiting for line data, a profile and departure")

    @property
    def events(self) -> list[dict]:
        """Every event published on train/events."""
        return self.outputs.events

    @property
    def outcome(self) -> str:
        return "waiting" if self.trip is None else self.trip.outcome

    @property
    def departed(self) -> bool:
        """A trip has started (and may have ended)."""
        return self.trip is not None

    @property
    def finished(self) -> bool:
        return self.trip is not None and self.trip.finished

    @property
    def stale_commands(self) -> int:
        """--rate: commands of this trip older than the watchdog hold, never applied."""
        return 0 if self.pacer is None else self.pacer.stale_commands

    @property
    def states_published(self) -> int:
        """`train/state` messages of the current trip, its departure lead included."""
        return 0 if self.trip is None else self.trip.k + self.trip.lead_steps + 1

    # -- inputs -------------------------------------------------------------------------------
    def _on_scenario(self, vehicle, line) -> None:
        if self.trip is not None and not self.trip.finished:
            return  # the running trip keeps its train
        rng = np.random.default_rng(self.settings["seed"])
        self.plant = TrainPlant(vehicle, line, self.params, rng=rng)
        if self.serves_line:
            self.service.set_train(self.plant, rng)
        self._maybe_depart()

    def _on_profile(self, profile) -> None:
        if self.trip is None or self.trip.finished:
            self.profile = profile
            self._maybe_depart()

    def _on_depart(self, msg) -> None:
        if self.guard.decode(json_from_msg, "train/depart", msg, self.run_id) is None:
            return
        if self.trip is None or self.trip.finished:  # a trip that runs keeps running
            self._depart_requested = True
            self._maybe_depart()

    def _on_command(self, data: bytes) -> None:
        trip = self.trip
        if trip is None or trip.outcome != "running":
            return
        row = self.guard.decode(self._command_codec.decode_cdr, data)
        if row is None:
            return
        self.pacer.command(int(row[0]), float(row[2]), self._lost)

    def _lost(self) -> bool:
        """Whether the injected faults lose this command."""
        return self._command_faults is not None and self._command_faults.lost_now()

    # -- the trip -----------------------------------------------------------------------------
    def _maybe_depart(self) -> None:
        if not self._depart_requested or (self.trip is not None and not self.trip.finished):
            return
        if self.serves_line:
            waiting = None if self.service.ready() else "the timetable and the first section"
            refused = None
        else:
            waiting, refused = departure_blocker(self.plant and self.plant.line, self.profile)
        if waiting:
            # Logged, not published: whether the profile or the departure comes first is a
            # race, and the recording of a lockstep run must not depend on it.
            self.get_logger().info(f"departure requested: waiting for {waiting}")
        elif refused:  # no departure on a profile for another interval
            self.outputs.status("waiting", f"departure refused: {refused}; waiting for a "
                                 "profile of this interval")
        elif self._gate.ready(self._tracking()):   # else it calls again when it has looked
            self._depart()

    def _depart(self) -> None:
        s = self.settings
        dt = self.params.dt_s
        self._depart_requested = False
        if self.trip is not None:  # the next trip of a service: /clock runs on
            self._clock_base_steps += self.trip.k + self.trip.lead_steps + 1
        self.trips += 1
        self.times.depart()
        trip_args = (s["dwell_s"], s["max_overrun_s"], s["watchdog_hold_s"],
                     s["watchdog_brake_mps2"])
        if self.serves_line:
            self.trip = self.service.start_trip(trip_args)
        else:
            self.trip = PlantTrip(self.plant, *trip_args)
            end_s = ReferenceTable.from_profile(self.profile, dt).end_time_s
            self.trip.depart(float(self.profile.s_m[0]), float(self.profile.v_mps[0]), end_s)
        self.outputs.status("running", "departed", trip=self.trips,
                             **{k: getattr(self.params, k) for k in _PLANT_FIELDS})
        if self._gate.late:
            self._event("readers-missing", self._gate.late)
        self.pacer = Pacer(self, self.trip, s["rate"], s["command_timeout_s"],
                           self._after_step, s["replan_wait_s"],
                           self.trip.awaiting_replan if self.serves_line else None)
        self._publish_step()

    def _after_step(self) -> None:
        trip = self.trip
        for event in trip.take_events():
            self._event(*event)
        if trip.finished:
            self._finish()
        self._publish_step()

    def _publish_step(self) -> None:
        trip = self.trip
        elapsed = trip.steps if self.serves_line else trip.k + trip.lead_steps
        self.outputs.step(trip, self._clock_base_steps + elapsed)

    def _finish(self) -> None:
        self.times.finish()
        self.pacer.stop()
        trip = self.trip
        extra = (dict(service_time_s=trip.service_time_s, legs_run=len(trip.stations))
                 if self.serves_line else {})
        self.outputs.finished(trip, self.trips, **extra, **self._fault_counts())

    def _fault_counts(self) -> dict:
        """The trip's injected command faults, stale commands and foreign messages, where
        there are any."""
        counts = {"command_faults": self._command_faults and self._command_faults.counts(),
                  "stale_commands": self.stale_commands,
                  "foreign_messages": self.guard.foreign_counts()}
        return {name: count for name, count in counts.items() if count}

    def _event(self, kind: str, message: str, fields: dict | None = None) -> None:
        trip = self.trip
        plant = trip.plant if trip is not None and self.serves_line else self.plant
        self.outputs.event(kind, message, trip.k if trip is not None else 0,
                           plant.state if plant is not None else None, fields)

    def _tracking(self) -> str | None:
        """What the controller must report it tracks before a trip departs."""
        if self.serves_line:
            return SERVICE_TRACKING
        return None if self.profile is None else self.profile.digest()

    def missing_readers(self) -> list[str]:
        """The readers the departure still waits for (`DepartureGate.missing`)."""
        return self._gate.missing(self._tracking())


def main(args: list[str] | None = None) -> int:
    """Entry point of the node in its own process."""
    return run_node(TrainPlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
