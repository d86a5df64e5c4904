"""`Scenario`: every option of a run through the node graph, and each node's parameters for it.

Imports no rclpy. The fields come from the parameter table (`nodes/parameters.py`): one field
per `Parameter.scenario` name, with that parameter's default (a field that feeds several nodes,
`delay_s` say, sets each of them), plus the launcher's own fields below. `node_parameters`
turns a scenario into each node's ROS parameters, the same for one process and `--processes`.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from metro_ato.nodes.parameters import NODES, Parameter

# The launcher's fields that are no node parameter.
LAUNCHER_FIELDS: tuple[tuple[str, type, Any], ...] = (
    ("namespace", str, ""),      # ROS namespace of the train's topics ('' = the root)
    ("run_id", str, ""),         # this run's id in every message ('' = accept any)
)


def scenario_parameters() -> dict[str, list[tuple[str, Parameter]]]:
    """{scenario field: [(node, parameter), ...]} of every parameter the scenario sets."""
    fields: dict[str, list[tuple[str, Parameter]]] = {}
    for node, spec in NODES.items():
        for p in spec.parameters:
            if p.scenario:
                fields.setdefault(p.scenario, []).append((node, p))
    return fields


def field_range(field: str) -> tuple[float | None, float | None, bool]:
    """(low, high, low excluded) of a scenario field: what every node it feeds accepts."""
    params = [p for _, p in scenario_parameters()[field]]
    lows = [(p.low, p.strict_low) for p in params if p.low is not None]
    highs = [p.high for p in params if p.high is not None]
    low, strict = max(lows) if lows else (None, False)
    return low, (min(highs) if highs else None), strict


def field_parameter(field: str) -> Parameter:
    """The (first) parameter a scenario field sets: its type, default, description."""
    return scenario_parameters()[field][0][1]


def _scenario_class():
    fields = []
    for name, params in scenario_parameters().items():
        first = params[0][1]
        defaults = {p.default for _, p in params}
        if len(defaults) != 1:
            raise RuntimeError(f"nodes/parameters.py: scenario field {name!r} has the "
                               f"defaults {sorted(map(str, defaults))} in different nodes")
        fields.append((name, first.type, dataclasses.field(default=first.default)))
    fields += [(name, kind, dataclasses.field(default=default))
               for name, kind, default in LAUNCHER_FIELDS]
    cls = dataclasses.make_dataclass("Scenario", fields, frozen=True,
                                     namespace={"as_dict": lambda self: dataclasses.asdict(self)})
    cls.__doc__ = ("Every option of a run (fields from nodes/parameters.py, see the module "
                   "docstring of metro_ato.launch.scenario).")
    cls.__module__ = __name__
    return cls


Scenario = _scenario_class()


def node_parameters(scenario, output_mcap: str | None) -> dict[str, dict[str, Any]]:
    """Each node's ROS parameters for `scenario`: the fields it sets, the run id, the readers
    the departure waits for, sim time; the recorder only with an `output_mcap`."""
    recorder = ",recorder" if output_mcap is not None else ""
    launcher_set = {
        "recorder": {"output": output_mcap or ""},
        "tracking_controller": {"command_readers": "train_plant" + recorder},
        "train_plant": {"departure_readers": "tracking_controller" + recorder},
    }
    params: dict[str, dict[str, Any]] = {}
    for node, spec in NODES.items():
        if node == "recorder" and output_mcap is None:
            continue
        values: dict[str, Any] = {"use_sim_time": True} if spec.sim_time else {}
        for p in spec.parameters:
            if p.scenario:
                values[p.name] = p.type(getattr(scenario, p.scenario))
        values.update(launcher_set.get(node, {}))
        values["run_id"] = scenario.run_id
        params[node] = values
    return params
