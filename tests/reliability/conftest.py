"""The graph tests' DDS isolation (fresh context, own domain id, localhost discovery)."""
from tests.graph.conftest import ros_context  # noqa: F401
