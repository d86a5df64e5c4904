"""The decoded view's topics: names, fields with units, and their JSON schemas.

Every view topic lives under the run's namespace beside the contract topics (`/view/train`,
or `/train1/view/train` with `--namespace train1`). JSON messages, so that a plot names a field
(`/view/train.v_ref_mps`) instead of an array index (`/train/command.data[4]`).
"""
from __future__ import annotations

from dataclasses import dataclass

# /view/train: one message per plant step: the state, the command that answered it, and what
# follows from both. Field -> description (units in the names).
TRAIN_FIELDS: dict[str, str] = {
    "trip": "trip of the service, from 1",
    "step": "plant step of the trip (negative: the departure lead)",
    "t_s": "time since the departure [s]",
    "s_m": "position from the departure stop [m]",
    "v_mps": "speed [m/s]",
    "a_mps2": "acceleration over the last step [m/s^2]",
    "actuator_mps2": "acceleration the actuator delivers [m/s^2]",
    "traction_n": "traction force [N]",
    "braking_n": "braking force [N]",
    "emergency": "0 the controller drives, 1 watchdog brake, 2 ATP emergency brake",
    "command_fresh": "1: the command fields are the command that answered this state; 0: no "
                     "command came for it, they hold the last one (as the plant does)",
    "a_cmd_mps2": "commanded acceleration [m/s^2]",
    "v_ref_mps": "the controller's reference speed [m/s]",
    "s_ref_m": "the controller's reference position [m]",
    "command_status": "0 ok, 1 saturated, 2 invalid input, 3 holding, 4 stale, 5 foreign profile, "
                      "6 guarded",
    "speed_error_mps": "v_mps - v_ref_mps [m/s]",
    "position_error_m": "s_m - s_ref_m [m]",
    "energy_kJ": "traction energy at the wheel since the departure (Eq. 11-13) [kJ]",
    "safety_limit_mps": "safety (warning) limit at s_m [m/s]",
    "line_limit_mps": "fixed line speed limit at s_m [m/s]",
    "ebi_mps": "emergency brake intervention limit at s_m [m/s]",
    "margin_mps": "safety_limit_mps - v_mps [m/s]",
    "line_position_m": "position along the run: s_m plus the earlier intervals' lengths [m]",
    "ref_line_position_m": "s_ref_m along the run, like line_position_m [m]",
}
# Every message has every field (a Plot over a custom x axis pairs its series by index: a field
# missing from one message would shift its series against the others), except the limit fields
# before the safety limits have come (they come before the departure).
LIMIT_FIELDS = ("safety_limit_mps", "line_limit_mps", "ebi_mps", "margin_mps")

# /view/line: the whole interval on one distance grid (latched), for a plot of the plan under
# the limits before the train gets there.
LINE_FIELDS: dict[str, str] = {
    "s_m": "distance grid [m]",
    "plan_v_mps": "planned speed at s_m [m/s] (null before a plan)",
    "safety_mps": "safety (warning) limit [m/s]",
    "line_mps": "fixed line speed limit [m/s]",
    "ebi_mps": "emergency brake intervention limit [m/s]",
}
# /view/plan: the reference profile as planned (latched).
PLAN_FIELDS: dict[str, str] = {
    "t_s": "time since the departure [s]",
    "s_m": "position [m]",
    "v_mps": "speed [m/s]",
    "a_mps2": "acceleration [m/s^2]",
    "mode": "driving mode of the sample",
}


@dataclass(frozen=True)
class ViewTopic:
    """One topic of the decoded view: its name under the namespace, schema and history kept for
    a client that subscribes late (0: a stream)."""

    name: str
    schema_name: str
    schema: dict
    history: int


def _object(title: str, fields: dict[str, str], array: bool = False) -> dict:
    item = {"type": "number"}
    return {"title": title, "type": "object", "properties": {
        name: ({"type": "array", "items": item, "description": text} if array else
               {"type": "number", "description": text}) for name, text in fields.items()}}


def _log_schema() -> dict:
    """foxglove.Log as JSON: what Foxglove's and Lichtblick's Log panel read."""
    return {"title": "foxglove.Log", "type": "object", "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                       "nsec": {"type": "integer"}}},
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string", "description": "the topic the entry comes from"},
        "file": {"type": "string"},
        "line": {"type": "integer"}}}


EVENTS_HISTORY = 1000   # log entries a late client still gets


def view_topics(namespace: str = "") -> dict[str, ViewTopic]:
    """Every view topic under `namespace` ('' or '/ns'), by short name."""
    base = f"{namespace.rstrip('/')}/view"
    return {
        "train": ViewTopic(f"{base}/train", "metro_ato.view.Train",
                           _object("metro_ato.view.Train", TRAIN_FIELDS), 0),
        "line": ViewTopic(f"{base}/line", "metro_ato.view.Line",
                          _object("metro_ato.view.Line", LINE_FIELDS, array=True), 1),
        "plan": ViewTopic(f"{base}/plan", "metro_ato.view.Plan",
                          _object("metro_ato.view.Plan", PLAN_FIELDS, array=True), 1),
        "events": ViewTopic(f"{base}/events", "foxglove.Log", _log_schema(), EVENTS_HISTORY),
    }


def contract_suffix(topic: str) -> str:
    """'/train1/train/state' -> 'train/state'; '/clock' stays '/clock'."""
    if topic == "/clock":
        return topic
    parts = topic.strip("/").split("/")
    return "/".join(parts[-2:])
