"""The controller node's line service: the running leg's supervisor over `plan/sections`.

The plant's step counter starts again at every leg's departure lead: a step lower than the
last one starts the next leg, tracked on that leg's section (the latest revision) on the
served line or, down the track, its reversal. A newer revision of the running leg is
switched to without a step in the command (`service.closed_loop.switch_section`).
"""
from __future__ import annotations

from typing import Callable

from metro_ato.control.registry import make_supervised
from metro_ato.control.supervision import Supervisor
from metro_ato.model.tables import TrainTables
from metro_ato.nodes.service_inbox import SectionInbox
from metro_ato.service.closed_loop import switch_section


class ServiceTracking:
    """Legs, their directions' lines and the running leg's supervisor; `event(kind, step,
    t, message)` publishes a control event."""

    def __init__(self, node, settings: dict, stale_steps: int,
                 event: Callable[[str, int, float, str], None]) -> None:
        self._settings, self._stale_steps, self._event = settings, stale_steps, event
        self.inbox = SectionInbox(node, lambda legs: None, node.guard, node.run_id)
        self.leg, self._revision, self._last_step = -1, -1, -(2**62)
        self.supervisor: Supervisor | None = None
        self._vehicle = None
        self.lines: dict = {}

    def set_line(self, vehicle, line, tables: TrainTables) -> None:
        """The served line (up) and its reversal (down), each with its tables."""
        down = line.reversed()
        self._vehicle = vehicle
        self.lines = {"up": (line, tables), "down": (down, TrainTables(vehicle, down))}

    def supervisor_at(self, step: int, t: float, s_m: float, v_mps: float):
        """The supervisor of the running leg: a new one when the plant starts a leg, switched
        to a newer section of the leg as it comes (None: the leg has no section yet)."""
        if step < self._last_step or self.leg < 0:
            self.leg, self.supervisor, self._revision = self.leg + 1, None, -1
        self._last_step = step
        section = self.inbox.sections.get(self.leg)
        if section is None or section.revision == self._revision:
            return self.supervisor
        line, tables = self.lines[self.inbox.directions[self.leg]]
        s = self._settings
        if self.supervisor is None:
            self.supervisor = make_supervised(s["controller"], s["delay_s"], s["lag_s"],
                                              s["dt_s"], tables, section.profile,
                                              self._vehicle, line, self._stale_steps)
        else:
            how = switch_section(self.supervisor, section.profile, t, s_m, v_mps)
            self._event("section-switched", step, t, f"leg {self.leg}: revision "
                        f"{section.revision} in ({how})")
            if how == "recovering":   # the train is off the new section: the planner hears
                self._event("reference-recovered", step, t, f"train at {s_m:.1f} m, "
                            f"{v_mps:.2f} m/s: recovery reference onto revision "
                            f"{section.revision}")
        self._revision = section.revision
        return self.supervisor
