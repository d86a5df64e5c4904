"""Fault-injection tests use the graph tests' DDS isolation (fresh context, own domain id)."""
from tests.graph.conftest import ros_context  # noqa: F401 (a fixture)
