"""Line/vehicle data server node: loads a line interval and a train, publishes them latched.

Parameters (msg_config/line_data_server.yaml): line_file, train_file ('' = the Qingdao
interval and train), from_stop, to_stop (-1 = from_stop + 1), regenerative_braking,
receptivity and auxiliary_power_kw (-1 = the train file's; model/energy.py); whole_line (a
line service): the whole line with all its stations instead of the interval. A
parameter change reloads the data and publishes it again; a bad file is rejected (the
parameter change fails with the loader's message) and the last good data keep being served.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_msgs.msg import String

from metro_ato.errors import MetroAtoError, ParameterError
from metro_ato.io import load_interval, load_line, load_train
from metro_ato.model.energy import with_supply
from metro_ato.io.documents import dump, line_to_document, train_to_document
from metro_ato.nodes.declare import declare_parameters
from metro_ato.nodes.identity import check_run_id, with_document_header
from metro_ato.nodes.messages import table_msg
from metro_ato.nodes.qos import publisher
from metro_ato.nodes.runtime import run_node
from metro_ato.safety import compute_safety_limits

NAME = "line_data_server"
DATA_PARAMETERS = ("line_file", "train_file", "from_stop", "to_stop", "regenerative_braking",
                   "receptivity", "auxiliary_power_kw")
# Declared with dynamic typing and checked here: rclpy's own type check answers a runtime
# change with "Wrong parameter type, expected '4' got '2'", which names neither.
TYPES = {"line_file": (str, "a bundled name or a file path (string)"),
         "train_file": (str, "a bundled name or a file path (string)"),
         "from_stop": (int, "a stop index (integer)"), "to_stop": (int, "a stop index (integer)"),
         "regenerative_braking": (bool, "true or false"),
         "receptivity": (float, "a share in [0, 1], or -1 (the train file's)"),
         "auxiliary_power_kw": (float, "a power >= 0 kW, or -1 (the train file's)")}


def check_types(values: dict) -> None:
    """ParameterError for a data parameter of the wrong type (they are dynamically typed)."""
    for name, value in values.items():
        expected, allowed = TYPES[name]
        ok = isinstance(value, expected) or (expected is float and isinstance(value, int))
        if not ok or (expected in (int, float) and isinstance(value, bool)):
            raise ParameterError(name, value, allowed, NAME)
        if expected is float and not (value == -1.0 or (
                0.0 <= value <= (1.0 if name == "receptivity" else math.inf))):
            raise ParameterError(name, value, allowed, NAME)


class LineDataServer(Node):
    """Serves one interval and train; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NAME, **kwargs)
        settings = declare_parameters(self, NAME)
        self.run_id = check_run_id(settings["run_id"])
        self.whole_line = bool(settings["whole_line"])
        self._line_pub = publisher(self, "line/description")
        self._vehicle_pub = publisher(self, "line/vehicle")
        self._limit_pub = publisher(self, "line/safety_limit")
        self.published_count = 0
        values = {p: settings[p] for p in DATA_PARAMETERS}
        check_types(values)
        self._current = self._load(values)  # a bad start-up file is fatal: raise
        self._publish(self._current)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _load(self, values: dict):
        to_stop = values["to_stop"] if values["to_stop"] >= 0 else None
        line = (load_line(values["line_file"] or None) if self.whole_line else
                load_interval(values["line_file"] or None, values["from_stop"], to_stop))
        vehicle = load_train(values["train_file"] or None,
                             regenerative_braking=bool(values["regenerative_braking"]))
        supply = {name: None if values[name] == -1.0 else float(values[name])
                  for name in ("receptivity", "auxiliary_power_kw")}
        vehicle = with_supply(vehicle, **supply)
        limits = compute_safety_limits(vehicle, line)
        return line, vehicle, limits

    def _publish(self, data) -> None:
        line, vehicle, limits = data
        self._line_pub.publish(String(data=with_document_header(
            dump(line_to_document(line)), self.run_id)))
        self._vehicle_pub.publish(String(data=with_document_header(
            dump(train_to_document(vehicle)), self.run_id)))
        rows = np.column_stack([limits.fixed.s_m, limits.fixed.v_mps, limits.ebi.v_mps,
                                limits.safety.v_mps])
        self._limit_pub.publish(table_msg("line/safety_limit", rows, self.run_id))
        self.published_count += 1
        self.get_logger().info(f"serving {line.name} ({line.length_m:.0f} m) with {vehicle.name}")

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = {p: self.get_parameter(p).value for p in DATA_PARAMETERS}
        changed = False
        for p in params:
            if p.name in values:
                values[p.name] = p.value
                changed = True
        if not changed:
            return SetParametersResult(successful=True)
        try:
            check_types(values)
            data = self._load(values)
        except MetroAtoError as exc:
            self.get_logger().error(f"keeping the current data: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self._current = data
        self._publish(data)
        return SetParametersResult(successful=True)


def main(args: list[str] | None = None) -> int:
    """Entry point of the node in its own process."""
    return run_node(LineDataServer, sys.argv if args is None else args)


if __name__ == "__main__":
    raise SystemExit(main())
