"""Delayed train plant node: the simulated train (`plant/trips.py`) and the source of `/clock`.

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
from metro_ato.plant.trips import TripSequence

NAME = "train_plant"
_PLANT_FIELDS = ("dt_s", "delay_s", "lag_s", "mass_error_pct", "resistance_error_pct",
                 "speed_noise_std_mps")


class TrainPlantNode(Node):
    """The plant of one train; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        s = self.settings = declare_parameters(self, NAME)
        self.run_id = check_run_id(s["run_id"])
        self.params = PlantParams(**{k: s[k] for k in _PLANT_FIELDS})
        self.guard = InputGuard(self, self._event)
        self.trips = TripSequence((s["dwell_s"], s["max_overrun_s"], s["watchdog_hold_s"],
                                   s["watchdog_brake_mps2"]))
        self.pacer: Pacer | None = None
        self.times = TripTimes()
        self._command_faults = make_injector(self, "fault_command_", self.params.dt_s)
        self._command_codec = RowCodec("train/command", run_id=self.run_id)
        self.outputs = PlantOutputs(self, self.run_id, self.params.dt_s)
        self.scenario_inbox = ScenarioInbox(self, self._on_scenario, self.guard, self.run_id)
        self.profile_inbox = ProfileInbox(self, self._on_profile, self.guard, self.run_id)
        # its inputs are subscribed in every graph (the contract's), used in a line service
        self.service = ServicePlant(self, s, self.params, self._maybe_depart)
        self.serves_line = bool(s["service"])
        self._inputs = [subscription(self, "train/depart", self._on_depart),
                        subscription(self, "train/command", self._on_command, raw=True)]
        self._gate = DepartureGate(self, self.outputs.stream_writers, self._inputs[1],
                                   s["departure_readers"], s["match_timeout_s"], self.guard,
                                   self.run_id, self._maybe_depart)
        self.outputs.status("waiting", "waiting for line data, a profile and departure")

    @property
    def events(self) -> list[dict]:
        """Every event published on train/events."""
        return self.outputs.events

    @property
    def stale_commands(self) -> int:
        """--rate: commands of this trip older than the watchdog hold, never applied."""
        return 0 if self.pacer is None else self.pacer.stale_commands

    # -- inputs -------------------------------------------------------------------------------
    def _on_scenario(self, vehicle, line) -> None:
        if self.trips.running:
            return  # the running trip keeps its train
        rng = np.random.default_rng(self.settings["seed"])
        self.trips.plant = TrainPlant(vehicle, line, self.params, rng=rng)
        if self.serves_line:
            self.service.set_train(self.trips.plant, rng)
        self._maybe_depart()

    def _on_profile(self, profile) -> None:
        if self.trips.take_profile(profile):
            self._maybe_depart()

    def _on_depart(self, msg) -> None:
        if self.guard.decode(json_from_msg, "train/depart", msg, self.run_id) is not None \
                and self.trips.request_departure():   # a trip that runs keeps running
            self._maybe_depart()

    def _on_command(self, data: bytes) -> None:
        trip = self.trips.trip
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
        if not self.trips.departure_due:
            return
        waiting, refused = (self.service if self.serves_line else self.trips).blocker()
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
        self.times.depart()
        trip = self.trips.start(self.service.start_trip(self.trips.trip_args)
                                if self.serves_line else None)
        self.outputs.status("running", "departed", trip=self.trips.count,
                             **{k: getattr(self.params, k) for k in _PLANT_FIELDS})
        if self._gate.late:
            self._event("readers-missing", self._gate.late)
        self.pacer = Pacer(self, trip, s["rate"], s["command_timeout_s"], self._after_step,
                           s["replan_wait_s"], trip.awaiting_replan if self.serves_line else None)
        self._publish_step()

    def _after_step(self) -> None:
        trip = self.trips.trip
        for event in trip.take_events():
            self._event(*event)
        if trip.finished:
            self._finish()
        self._publish_step()

    def _publish_step(self) -> None:
        self.outputs.step(self.trips.trip, self.trips.clock_steps)

    def _finish(self) -> None:
        self.times.finish()
        self.pacer.stop()
        trip = self.trips.trip
        extra = (dict(service_time_s=trip.service_time_s, legs_run=len(trip.stations))
                 if self.serves_line else {})
        self.outputs.finished(trip, self.trips.count, **extra, **self._fault_counts())

    def _fault_counts(self) -> dict:
        """The trip's injected command faults, stale commands and foreign messages, where
        there are any."""
        counts = {"command_faults": self._command_faults and self._command_faults.counts(),
                  "stale_commands": self.stale_commands,
                  "foreign_messages": self.guard.foreign_counts()}
        return {name: count for name, count in counts.items() if count}

    def _event(self, kind: str, message: str, fields: dict | None = None) -> None:
        trip = self.trips.trip
        plant = trip.plant if trip is not None and self.serves_line else self.trips.plant
        self.outputs.event(kind, message, trip.k if trip is not None else 0,
                           plant.state if plant is not None else None, fields)

    def _tracking(self) -> str | None:
        """What the controller must report it tracks before a trip departs: the profile's
        digest, kept with it (`TripSequence.take_profile`)."""
        return SERVICE_TRACKING if self.serves_line else self.trips.profile_digest

    def missing_readers(self) -> list[str]:
        """The readers the departure still waits for (`DepartureGate.missing`)."""
        return self._gate.missing(self._tracking())


def main(args: list[str] | None = None) -> int:
    """Entry point of the node in its own process."""
    return run_node(TrainPlantNode, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
