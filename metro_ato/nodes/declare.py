"""Declare a node's parameters from the table of `nodes/parameters.py` and read them back."""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                 SetParametersResult)
from rclpy.node import Node

from metro_ato.errors import ParameterError
from metro_ato.names import one_of
from metro_ato.nodes.parameters import NODES, Parameter


def descriptor(p: Parameter) -> ParameterDescriptor:
    """The ROS descriptor of `p`: its description, read-only flag and range."""
    description = p.description + (f" ({', '.join(p.choices)})" if p.choices else "")
    d = ParameterDescriptor(description=description, read_only=p.read_only,
                            dynamic_typing=p.dynamic_typing)
    if p.low is not None and p.high is not None and not p.dynamic_typing:
        if p.type is float:
            d.floating_point_range = [FloatingPointRange(from_value=float(p.low),
                                                         to_value=float(p.high))]
        elif p.type is int:
            d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high),
                                            step=1)]
    elif p.low is not None and p.type is int:  # dynamic typing keeps the range of an int
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    return d


def declare_parameters(node: Node, name: str) -> dict[str, Any]:
    """Declare every parameter of node `name` on `node`; {parameter: value}. A string outside
    its choices is a ParameterError naming the closest choice."""
    values = {}
    for p in NODES[name].parameters:
        node.declare_parameter(p.name, p.default, descriptor(p))
        values[p.name] = node.get_parameter(p.name).value
        check_choice(name, p, values[p.name])
    return values


def check_choice(node: str, p: Parameter, value: Any) -> None:
    """Raise ParameterError when `value` is not one of `p.choices` (if it has any)."""
    if p.choices and value not in p.choices:
        raise ParameterError(p.name, value, one_of(str(value), p.choices), node)


def accept_settings(node: str, settings: dict[str, Any], params) -> SetParametersResult:
    """The answer of node `node` to a change of its parameters (an on-set-parameters
    callback): each of `params` that `settings` holds is checked against its choices, then all
    of them are taken into `settings`; one outside its choices refuses them all, saying why."""
    changed = [p for p in params if p.name in settings]
    for p in changed:
        try:
            check_choice(node, NODES[node].parameter(p.name), p.value)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    for p in changed:
        settings[p.name] = p.value
    return SetParametersResult(successful=True)
