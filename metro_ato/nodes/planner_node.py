"""Profile planner node: plans a reference profile for the served interval and trip time.

Parameters (msg_config/profile_planner.yaml): method (rr-abc), trip_time_s, seed, budget
(0: the method's default), objective (traction | net), speed_limit (safety | line). A trip
time on `plan/request` replaces the parameter. Planning runs in a worker thread (`worker.py`)
so the node keeps answering; progress goes to `plan/progress`, the result to `plan/profile`
(latched) and the outcome, with the objective planned for, to `plan/status` (latched JSON).

A line service (`service`): the worker plans the journeys instead, publishes `plan/journey`
and `plan/sections` and re-plans on the train's and the controller's events
(`service_planning.py`); the 100 Hz loop never waits for it.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node

from metro_ato.errors import MetroAtoError
from metro_ato.nodes.declare import accept_settings, declare_parameters
from metro_ato.nodes.guard import InputGuard
from metro_ato.nodes.identity import check_run_id
from metro_ato.nodes.inbox import ScenarioInbox
from metro_ato.nodes.messages import json_from_msg, json_msg, table_msg
from metro_ato.nodes.qos import publisher, subscription
from metro_ato.nodes.runtime import run_node
from metro_ato.nodes.worker import Worker
from metro_ato.planning.api import PlanResult, plan
from metro_ato.planning.headroom import plan_for_tracking
from metro_ato.planning.problem import PlanningProblem
from metro_ato.profile import PROFILE_FIELDS

NAME = "profile_planner"


def plan_trip(problem: PlanningProblem, settings: dict, progress) -> PlanResult:
    """A single trip's plan: planned for tracking (`plan_for_tracking`) unless the
    `cell_traction_share` parameter is off."""
    method, seed, budget = settings["method"], settings["seed"], settings["budget"] or None
    if settings["cell_traction_share"]:
        return plan_for_tracking(problem, method, seed, budget, progress).result
    return plan(problem, method=method, rng=np.random.default_rng(seed), budget=budget,
                callback=progress)


class ProfilePlanner(Node):
    """Plans the profile of the served interval; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        self.settings = declare_parameters(self, NAME)
        self.run_id = check_run_id(self.settings["run_id"])
        self.guard = InputGuard(self)
        self._profile_pub = publisher(self, "plan/profile")
        self._status_pub = publisher(self, "plan/status")
        self._progress_pub = publisher(self, "plan/progress")
        self.journey_pub = publisher(self, "plan/journey")
        self.sections_pub = publisher(self, "plan/sections")
        self.service = None
        if self.settings["service"]:   # the journey planner's imports only for a service
            from metro_ato.nodes.service_planning import ServicePlanning
            self.service = ServicePlanning(self, self._publish_status)
        self.worker = Worker(self._work, "profile-planner")
        self._scenario = None
        self.result = None
        self.plans_done = 0
        self._publish_status("waiting", "waiting for the line and train data")
        self._inbox = ScenarioInbox(self, self._on_scenario, self.guard, self.run_id)
        self._request_sub = subscription(self, "plan/request", self._on_request)
        self._event_subs = [subscription(self, "train/events", self._on_train_event),
                            subscription(self, "control/events", self._on_control_event)]
        self.add_on_set_parameters_callback(
            lambda params: accept_settings(NAME, self.settings, params))

    # -- inputs -------------------------------------------------------------------------------
    def _on_scenario(self, vehicle, line) -> None:
        self._scenario = (vehicle, line)
        self._start()

    def _on_train_event(self, msg) -> None:
        event = self.guard.decode(json_from_msg, "train/events", msg, self.run_id)
        if self.service is not None and event is not None and \
                self.service.on_train_event(event, self.settings):
            self._start()

    def _on_control_event(self, msg) -> None:
        event = self.guard.decode(json_from_msg, "control/events", msg, self.run_id)
        if self.service is not None and event is not None and \
                self.service.on_control_event(event, self.settings):
            self._start()

    def _on_request(self, msg) -> None:
        value = float(msg.data)
        if not np.isfinite(value) or value <= 0:
            self.get_logger().error(f"plan/request: trip time {value!r} is not allowed: "
                                    "expected a finite time > 0 s")
            return
        self.settings["trip_time_s"] = value   # replaces the parameter's
        self._start()

    # -- planning -----------------------------------------------------------------------------
    def _start(self) -> None:
        if self._scenario is not None:
            self.worker.request()   # while it plans: once more when done

    def _work(self) -> None:
        """The worker thread's job: a plan (or the service's work). A failure is published on
        `plan/status`; the next request is still planned."""
        fields: dict = {}   # the status fields of the plan being made
        try:
            if self.service is None:
                self._plan_trip(fields)
            else:
                self._serve_line()
        except MetroAtoError as exc:
            self.get_logger().error(f"planning failed: {exc}")
            self._publish_status("failed", str(exc), **fields)
        except Exception as exc:  # noqa: BLE001 - a planner bug must not leave the train waiting
            self.get_logger().error(f"planning failed: internal error: {exc!r}")
            self._publish_status("failed", f"internal error in the planner: {exc!r}", **fields)

    def _plan_trip(self, fields: dict) -> None:
        vehicle, line = self._scenario
        s = dict(self.settings)
        method, objective = s["method"], s["objective"]
        trip = float(s["trip_time_s"])
        fields.update(method=method, objective=objective, trip_time_s=trip)
        self._publish_status("planning", f"{method} for {trip:g} s, objective {objective}",
                             **fields)
        start = time.perf_counter()

        def progress(iteration: int, evaluations: int, best: float) -> None:
            self._progress_pub.publish(table_msg("plan/progress", [
                iteration, evaluations, best, time.perf_counter() - start], self.run_id))

        problem = PlanningProblem(
            vehicle, line, trip, speed_limit=s["speed_limit"],
            traction_share=s["traction_share"], braking_share=s["braking_share"],
            speed_margin_mps=s["speed_margin_mps"], objective=objective)
        result = plan_trip(problem, s, progress)
        profile = result.profile
        rows = np.column_stack([getattr(profile, f) for f in PROFILE_FIELDS])
        self._profile_pub.publish(table_msg("plan/profile", rows, self.run_id))
        self.result = result
        self.plans_done += 1
        self._publish_status(
            "ready", result.message, **fields, running_time_s=result.running_time_s,
            energy_kJ=result.energy_j / 1e3, **result.electrical.kpis(),
            evaluations=result.nfev, wall_time_s=result.wall_time_s, success=result.success)

    def _serve_line(self) -> None:
        if self.service.planner is None:
            vehicle, line = self._scenario
            self._publish_status("planning", "the line service's journeys")
            self.service.plan(vehicle, line, dict(self.settings))
            self.plans_done += 1
        self.service.work()

    def destroy_node(self) -> None:
        """Let a running plan or re-plan finish first: its thread publishes on this node."""
        self.worker.join(timeout_s=60.0)
        super().destroy_node()

    def _publish_status(self, state: str, message: str, **extra) -> None:
        self._status_pub.publish(json_msg({"state": state, "message": message, **extra},
                                          self.run_id))


def main(args: list[str] | None = None) -> int:
    """Entry point of the node in its own process."""
    return run_node(ProfilePlanner, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
