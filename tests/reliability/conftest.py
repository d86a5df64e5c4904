"""The graph tests' DDS isolation (fresh context, own domain id, localhost discovery)."""
from tests.graph.conftest import release_domain_id, reserve_domain_id, ros_context  # noqa: F401
