"""The trips one simulated train makes in a run, one after another: the plant node's core.

The train (`plant`) and the profile of a single trip are taken in between trips only: a
running trip keeps its own. The profile's `SpeedProfile.digest()` is computed once, when the
profile is taken in, and kept with it (`profile_digest`: what the controller must report
tracking before the train departs, nodes/departure.py). A departure asked for (`train/depart`)
while no trip runs waits for the line data and a profile of this interval (`blocker`); `start`
then departs the next trip: a PlantTrip on the profile, or a line service's LineTrip
(service/line_trip.py) that the caller made. `/clock` counts on across the trips
(`clock_steps`); each trip's own `steps` count from its departure lead.
"""
from __future__ import annotations

from typing import Any

from metro_ato.control.base import ReferenceTable
from metro_ato.plant.train_plant import TrainPlant
from metro_ato.plant.trip import PlantTrip
from metro_ato.profile import SpeedProfile, profile_mismatch


class TripSequence:
    """The trips of one plant in a run; see the module docstring. `trip_args`: PlantTrip's
    (dwell_s, max_overrun_s, watchdog_hold_s, watchdog_brake_mps2)."""

    def __init__(self, trip_args: tuple[float, float, float, float]) -> None:
        self.trip_args = trip_args
        self.plant: TrainPlant | None = None     # the train of the next trip
        self.profile: SpeedProfile | None = None  # the profile of the next single trip
        self.profile_digest: str | None = None    # its `digest()`
        self.trip: Any = None   # the running or the last trip: a PlantTrip or a LineTrip
        self.count = 0          # trips started
        self.depart_requested = False
        self._clock_base_steps = 0   # /clock steps of the trips before this one

    @property
    def departed(self) -> bool:
        """A trip has started (and may have ended)."""
        return self.trip is not None

    @property
    def running(self) -> bool:
        return self.trip is not None and not self.trip.finished

    @property
    def finished(self) -> bool:
        """The latest trip has ended."""
        return self.trip is not None and self.trip.finished

    @property
    def outcome(self) -> str:
        return "waiting" if self.trip is None else self.trip.outcome

    def take_profile(self, profile: SpeedProfile) -> bool:
        """The profile of the next single trip, with its digest; False (not taken) while a
        trip runs."""
        if self.running:
            return False
        self.profile, self.profile_digest = profile, profile.digest()
        return True

    def request_departure(self) -> bool:
        """Ask for the next trip; False (ignored) while a trip runs: it keeps running."""
        if self.running:
            return False
        self.depart_requested = True
        return True

    @property
    def departure_due(self) -> bool:
        """A departure is asked for and no trip runs."""
        return self.depart_requested and not self.running

    def blocker(self) -> tuple[str | None, str | None]:
        """(what a single trip's departure still waits for, why it refuses the profile at
        hand: `profile_mismatch`): both None when the train may leave."""
        if self.plant is None or self.profile is None:
            return ("line data" if self.plant is None else "a profile"), None
        return None, profile_mismatch(self.profile, self.plant.line)

    def start(self, trip: Any = None) -> Any:
        """Depart the next trip and return it: `trip` (a line service's LineTrip, started),
        or else a PlantTrip of the train from the start of the profile to its end."""
        self.depart_requested = False
        if self.trip is not None:   # /clock runs on from the last trip's last state
            self._clock_base_steps += self.trip.steps + 1
        self.count += 1
        if trip is None:
            trip = PlantTrip(self.plant, *self.trip_args)
            end_s = ReferenceTable.from_profile(self.profile, trip.dt_s).end_time_s
            trip.depart(float(self.profile.s_m[0]), float(self.profile.v_mps[0]), end_s)
        self.trip = trip
        return trip

    @property
    def clock_steps(self) -> int:
        """The run's step (`/clock`) of the current trip's current state."""
        return self._clock_base_steps + self.trip.steps

    @property
    def states_published(self) -> int:
        """`train/state` messages of the current trip, its departure lead's included."""
        return 0 if self.trip is None else self.trip.steps + 1
