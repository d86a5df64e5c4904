"""A line service in the core: LineTrip + a supervised controller per leg + re-planning.

The loop the node graph runs, in one thread: step k, the leg's `Supervisor` answers the
measured state with a command, the `LineTrip` applies it. At every station the controller
holds the train (its reference has ended); when the doors close it takes the next leg's
section. With `replanning`, a departure more than `replan_threshold_s` off the plan
(`departure-moved`, at the start of the dwell) re-plans the journey from the stop at the
departure time, as the graph's planner does (`moved_departure_replan`), and a controller that had to recover the
train mid-section (a watchdog or ATP brake, a stale episode) re-plans from the train's state;
here the re-plan is in at once (the graph's planner works in a thread meanwhile, and the
controller tracks its recovery reference until the new section is in: `switch_section`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from metro_ato.control.base import ReferenceTable
from metro_ato.control.recovery import recovery_profile
from metro_ato.control.registry import make_supervised
from metro_ato.control.supervision import RECOVER_MIN_DV_MPS, RECOVER_MIN_GAP_M, Supervisor
from metro_ato.model.tables import TrainTables
from metro_ato.plant.train_plant import PlantParams, TrainPlant
from metro_ato.profile import SpeedProfile
from metro_ato.service.line_trip import LineTrip
from metro_ato.service.planner import ServicePlanner, moved_departure_replan

REPLAN_THRESHOLD_S = 1.0


def switch_section(supervisor: Supervisor, profile: SpeedProfile, t_s: float, s_m: float,
                   v_mps: float) -> str:
    """Track `profile` (leg time) from now on without a step in the command: the controller
    keeps its state; when the train is off the new profile by more than the supervisor's
    recovery thresholds it tracks a recovery reference onto it from where it is. Returns
    'tracking' or 'recovering'."""
    supervisor.profile = profile
    reference = ReferenceTable.from_profile(profile, supervisor.dt_s)
    start_s = float(profile.t_s[0])   # a section re-planned mid-leg starts after t = 0
    s_ref, v_ref, _ = reference.at(t_s - start_s)
    supervisor.reference_ok = True
    if abs(s_ref - s_m) <= RECOVER_MIN_GAP_M and abs(v_ref - v_mps) <= RECOVER_MIN_DV_MPS \
            or t_s <= 0.0:
        supervisor.reference, supervisor.time_offset_s = reference, start_s
        return "tracking"
    recovery = recovery_profile(profile, supervisor.vehicle, supervisor.line, s_m, v_mps)
    supervisor.reference = ReferenceTable.from_profile(recovery, supervisor.dt_s)
    supervisor.time_offset_s = t_s
    return "recovering"


def section_end_s(profile: SpeedProfile, dt_s: float) -> float:
    """Where a section's reference ends, in its leg's time (as the controller's table)."""
    return float(profile.t_s[0]) + ReferenceTable.from_profile(profile, dt_s).end_time_s


@dataclass
class ServiceRun:
    """What a service run did: per leg its stations record, energy and time, the events,
    the re-plans, and a decimated trace (service time, position, speed, direction)."""

    outcome: str
    stations: list[dict[str, Any]]
    events: list[tuple[str, str, dict[str, Any]]]
    replans: list[Any]
    planned_energy_j: float
    trace: dict[str, np.ndarray] = field(default_factory=dict)


def make_plants(plans, vehicle, params: PlantParams, rng) -> dict[str, TrainPlant]:
    """One plant per direction (one random stream)."""
    return {d: TrainPlant(vehicle, plan.journey.line, params, rng=rng) for d, plan in plans.items()}


def run_service(planner: ServicePlanner, vehicle, params: PlantParams,
                controller: str = "atsmc-dob", rng: np.random.Generator | None = None, extensions: dict[int, float] | None = None,
                replanning: bool = True, replan_threshold_s: float = REPLAN_THRESHOLD_S,
                trace_every: int = 50) -> ServiceRun:
    """Run the whole service of `planner` (see the module docstring)."""
    plans, dt = planner.plans, params.dt_s
    if rng is None:
        rng = np.random.default_rng(1)
    plants = make_plants(plans, vehicle, params, rng)
    tables = {d: TrainTables(vehicle, p.line) for d, p in plants.items()}

    def section_of(leg: int):
        s = planner.section(leg)
        return s.departure_s, section_end_s(s.profile, dt)

    trip = LineTrip(plants, planner.schedule, section_of, extensions,
                    replan_threshold_s=replan_threshold_s)
    trip.start()
    supervisors: dict[int, Supervisor] = {}
    energy = [0.0] * len(planner.schedule.legs)
    events, trace = [], {"t_s": [], "s_m": [], "v_mps": [], "journey": []}
    state = trip.plant.state
    while not trip.finished:
        leg = trip.leg
        sl = planner.schedule.legs[leg]
        supervisor = supervisors.get(leg)
        if supervisor is None:
            supervisors.pop(leg - 1, None)
            supervisor = supervisors[leg] = make_supervised(
                controller, params.delay_s, params.lag_s, dt, tables[sl.direction],
                planner.section(leg).profile, vehicle, plants[sl.direction].line, 1 << 30)
        k = trip.k
        a_cmd = supervisor.command(k, k * dt, state[7], state[8], True,
                                   trip.plant.emergency_braking)
        for kind, _step, t_s, message in supervisor.take_events():
            events.append((kind, message, {"leg": leg, "t_s": t_s}))
            request = (planner.off_plan_replan(leg, trip.departed_s, t_s, state[1], state[2])
                       if kind == "reference-recovered" and replanning else None)
            if request is not None:
                sections = planner.replan(request)
                switch_section(supervisor, sections[0].profile, t_s, state[7], state[8])
                trip.retime(section_of(leg)[1])
        before = state
        state = trip.step_with(a_cmd, k)
        if trip.leg == leg and k >= 0:
            energy[leg] += max(state[4], 0.0) * (state[1] - before[1])
        if trip.steps % trace_every == 0:
            trace["t_s"].append(trip.service_time_s)
            trace["s_m"].append(state[1])
            trace["v_mps"].append(state[2])
            trace["journey"].append(sl.journey)
        for kind, message, fields in trip.take_events():
            events.append((kind, message, fields))
            if kind == "departure-moved" and replanning:   # the doors close on it
                planner.replan(moved_departure_replan(planner.schedule, fields))
    for record in trip.stations:
        record["energy_j"] = energy[record["leg"]]
        record["planned_energy_j"] = planner.timetable_section(record["leg"]).energy_j
    return ServiceRun(trip.outcome, trip.stations, events, list(planner.replans),
                      planner.planned_energy_j(),
                      {k: np.asarray(v) for k, v in trace.items()})
