"""A single trip's tracking: the supervised controller (`supervision.py`) on the profile at hand.

The controller node's core outside a line service (there: nodes/service_controller.py). The
supervisor is built once the train, the line and a profile are in, and built again for each new
profile. A profile that does not belong to the line data (`profile.profile_mismatch`) is
refused: before the first good one nothing is tracked (a `profile-rejected` event), after it
the running supervisor holds its reference (`Supervisor.hold_reference`). A step lower than the
last one answered starts the plant's next trip on the same profile (`Supervisor.new_trip`).
"""
from __future__ import annotations

from metro_ato.control.registry import make_supervised
from metro_ato.control.supervision import Supervisor
from metro_ato.model.line import Line
from metro_ato.model.tables import TrainTables
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile, profile_mismatch


class TripTracking:
    """The supervisor of a single trip; see the module docstring. `controller`, `delay_s`,
    `lag_s`, `dt_s` and `stale_steps` as `make_supervised` takes them."""

    def __init__(self, controller: str, delay_s: float, lag_s: float, dt_s: float,
                 stale_steps: int) -> None:
        self._controller = (controller, delay_s, lag_s, dt_s)
        self._stale_steps = stale_steps
        self.supervisor: Supervisor | None = None
        self.tracking: str | None = None          # the digest of the profile tracked
        self.profile: SpeedProfile | None = None  # the latest profile that came
        self._train: tuple[Vehicle, Line, TrainTables] | None = None
        self._last_step = -(2**62)
        self.events: list[tuple[str, int, float, str]] = []

    def set_line(self, vehicle: Vehicle, line: Line, tables: TrainTables) -> None:
        """The train and the line to track on (`tables`: the train's on that line)."""
        self._train = (vehicle, line, tables)

    def build(self) -> tuple[str, str] | None:
        """Track the profile at hand on the line at hand; returns the controller's status
        after it: ("ready", what it tracks) for a new supervisor, ("waiting" | "holding",
        why the profile is refused) with an event, None while the line or a profile is
        missing."""
        if self._train is None or self.profile is None:
            return None
        vehicle, line, tables = self._train
        mismatch = profile_mismatch(self.profile, line)
        if mismatch is not None:   # a stale or foreign reference: nothing is tracked on it
            if self.supervisor is None:
                self.events.append(("profile-rejected", 0, 0.0, mismatch))
                return "waiting", f"profile rejected: {mismatch}"
            self.supervisor.hold_reference(mismatch)
            return "holding", f"profile rejected: {mismatch}"
        self.tracking = self.profile.digest()
        self.supervisor = make_supervised(*self._controller, tables, self.profile, vehicle, line,
                                          self._stale_steps)
        return "ready", f"tracking a {self.supervisor.reference.end_time_s:.1f} s profile"

    def supervisor_at(self, step: int) -> Supervisor | None:
        """The supervisor that answers the state of `step` (None: nothing tracked yet)."""
        supervisor = self.supervisor
        if supervisor is not None:
            if step < self._last_step:   # the plant started another trip
                supervisor.new_trip()
            self._last_step = step
        return supervisor

    def take_events(self) -> list[tuple[str, int, float, str]]:
        """The (kind, step, t_s, message) events since the last call: its own, then the
        supervisor's."""
        events, self.events = self.events, []
        if self.supervisor is not None:
            events += self.supervisor.take_events()
        return events
