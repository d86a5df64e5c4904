"""How the plant node paces its trip: lockstep or a wall-clock rate.

Lockstep (rate 0): a command for the current step makes the next step at once; a steady timer
notices a controller silent for `command_timeout_s` of wall time, after which the trip steps at
real-time pace on its watchdog (`PlantTrip.step_without`) until commands return. A line
service's departure that awaits its re-plan (`LineTrip.awaiting_replan`) keeps the command and
the simulated clock until `resume()` finds the re-plan in, or for `replan_wait_s` of wall time
(then the train departs on the section it has: `LineTrip.give_up_replan`). At a rate
r > 0 a steady timer steps every dt / r seconds, catching up when a tick is late, each step
with the newest fresh command (`PlantTrip.offer`) or on the watchdog.
"""
from __future__ import annotations

import time
from typing import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from metro_ato.plant.trip import OFFER_FRESH, OFFER_STALE, PlantTrip


def steady_clock() -> Clock:
    """A clock on monotonic time, unaffected by /clock and wall-clock jumps."""
    return Clock(clock_type=ClockType.STEADY_TIME)


LOOK_EVERY_S = 0.02   # how often a node looks again at the matches it waits for


class Poller:
    """Calls `look()` every `every_s` of steady time until it returns True or `stop()`."""

    def __init__(self, node, look: Callable[[], bool | None],
                 every_s: float = LOOK_EVERY_S) -> None:
        self._node, self._look = node, look
        self._timer = node.create_timer(every_s, self._tick, clock=steady_clock())

    def _tick(self) -> None:
        if self._look():
            self.stop()

    def stop(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None


class Pacer:
    """Steps `trip` on commands and timers; `after_step()` runs after every step."""

    def __init__(self, node: Node, trip: PlantTrip, rate: float, command_timeout_s: float,
                 after_step: Callable[[], None], replan_wait_s: float = 30.0,
                 awaiting_replan: Callable[[], bool] | None = None) -> None:
        """`awaiting_replan`: a line service's `LineTrip.awaiting_replan` (None: a trip)."""
        self.trip, self.rate, self.timeout_s = trip, rate, command_timeout_s
        self._after_step = after_step
        self.replan_wait_s = replan_wait_s
        self._held: tuple[float, int, Callable[[], bool]] | None = None   # lockstep
        self._held_since_s = 0.0
        self._awaiting = awaiting_replan
        self._dt = trip.dt_s
        self._command: tuple[float, int] | None = None   # the newest fresh one (rate > 0)
        self.stale_commands = 0          # rate > 0: commands older than the watchdog hold
        self.started_wall_s = self.step_wall_s = time.perf_counter()
        if rate > 0:
            self._timer = node.create_timer(self._dt / rate, self._on_tick, clock=steady_clock())
        else:
            self._timer = node.create_timer(min(self._dt, command_timeout_s / 2),
                                            self._on_watchdog_tick, clock=steady_clock())
        self._node = node

    def stop(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None

    def command(self, step: int, a_cmd_mps2: float, lost: Callable[[], bool]) -> None:
        """A command for `step` arrived; `lost()` says whether the injected faults lose it
        (asked only of a command that would be used)."""
        trip = self.trip
        if self.rate > 0:  # real time: the newest fresh command is applied
            verdict = trip.offer(step)
            self.stale_commands += verdict == OFFER_STALE
            if verdict == OFFER_FRESH and not lost():
                trip.command_arrived(a_cmd_mps2, step)
                self._command = (a_cmd_mps2, step)
        elif step == trip.k:  # lockstep answers the current step only
            self._held = (a_cmd_mps2, step, lost)
            self._held_since_s = time.perf_counter()
            self.resume()

    def resume(self) -> None:
        """Lockstep: step with the command kept, unless the departure still awaits its
        re-plan."""
        if self._held is None or self.trip.finished:
            return
        if self._awaiting is not None and self._awaiting():
            return
        (a_cmd_mps2, step, lost), self._held = self._held, None
        if lost():
            self.trip.step_without()
        else:
            self.trip.step_with(a_cmd_mps2, step)
        self._stepped()

    def _on_watchdog_tick(self) -> None:
        """Lockstep: step without the controller once it has been silent too long."""
        trip = self.trip
        if trip.finished:
            return
        if self._held is not None:   # the controller answered: the departure awaits a re-plan
            if time.perf_counter() - self._held_since_s >= self.replan_wait_s:
                trip.give_up_replan(f"no re-plan in {self.replan_wait_s:g} s of wall time")
                self.resume()
            return
        if time.perf_counter() - self.step_wall_s >= (self._dt if trip.silent
                                                      else self.timeout_s):
            trip.controller_silent(self.timeout_s)
            trip.step_without()
            self._stepped()

    def _on_tick(self) -> None:
        """Real time: catch up with the wall clock, each step with the latest command."""
        trip = self.trip
        due = int((time.perf_counter() - self.started_wall_s) * self.rate / self._dt)
        while not trip.finished and trip.steps < due:
            command, self._command = self._command, None
            if command is None:
                trip.step_without()
            else:
                trip.step_held(command[0])
            self._stepped()

    def _stepped(self) -> None:
        self.step_wall_s = time.perf_counter()
        self._after_step()
