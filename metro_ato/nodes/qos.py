"""rclpy QoS profiles and publisher/subscription helpers built from the topic contract."""
from __future__ import annotations

from importlib import import_module
from typing import Callable

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from metro_ato.nodes.contract import QosSpec, TopicSpec, topic

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE,
               "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}


def qos_profile(spec: QosSpec, depth: int | None = None) -> QoSProfile:
    """The rclpy QoS profile of a contract QoS (optionally another depth)."""
    return QoSProfile(reliability=_RELIABILITY[spec.reliability],
                      durability=_DURABILITY[spec.durability], history=_HISTORY[spec.history],
                      depth=spec.depth if depth is None else depth)


def message_class(type_name: str):
    """`std_msgs/msg/Float64MultiArray` -> the Python message class."""
    package, _, name = type_name.split("/")
    return getattr(import_module(f"{package}.msg"), name)


def publisher(node: Node, name: str):
    """A publisher of contract topic `name` with its type and QoS."""
    spec: TopicSpec = topic(name)
    return node.create_publisher(message_class(spec.type_name), spec.name, qos_profile(spec.qos))


def raw_publish(pub) -> Callable[[bytes], None]:
    """`pub.publish` for serialized bytes without rclpy's Python wrapper (a lock on the handle
    and two type checks per call, as dear as the publish itself): the bound `publish_raw` of
    the publisher's C++ handle. For the 100 Hz topics, published from the executor's thread
    while the node lives. rclpy has no public handle on it (pinned rclpy; tests/nodes cover
    it); without one, `pub.publish`."""
    impl = getattr(pub, "_Publisher__publisher", None)
    return pub.publish if impl is None else impl.publish_raw


# A reader of a latched topic keeps more than the writer's one sample: with two writers on a
# topic (another run on the same domain and namespace), depth 1 lets the foreign sample evict
# the run's own before the callback takes it.
LATCHED_READER_DEPTH = 16


def subscription(node: Node, name: str, callback, *, raw: bool = False, depth: int | None = None):
    """A subscription to contract topic `name` with its type and QoS."""
    spec: TopicSpec = topic(name)
    if depth is None and spec.qos.durability == "transient_local":
        depth = max(spec.qos.depth, LATCHED_READER_DEPTH)
    return node.create_subscription(message_class(spec.type_name), spec.name, callback,
                                    qos_profile(spec.qos, depth), raw=raw)


def node_names(value: str) -> list[str]:
    """The node names of a comma-separated parameter ("train_plant, recorder"), sorted."""
    return sorted({name.strip() for name in value.split(",") if name.strip()})


def unmatched_peers(node, endpoint, names) -> list[str]:
    """'topic: node' for each of `names` whose peer of `endpoint` (the readers of a writer,
    the writers of a reader) in this node's namespace the participant has not discovered,
    plus one entry while a discovered peer is not yet matched by `endpoint`. A node of the
    same name in another namespace (another run on the machine) is not the peer. The two sides
    match apart: a writer that matched a reader may send before the reader matched it, and a
    volatile reader drops those samples, so a start waits for both sides."""
    if not names:
        return []
    writes = hasattr(endpoint, "get_subscription_count")
    if writes:
        infos, matched = (node.get_subscriptions_info_by_topic(endpoint.topic_name),
                          endpoint.get_subscription_count())
    else:
        infos, matched = (node.get_publishers_info_by_topic(endpoint.topic_name),
                          endpoint.get_publisher_count())
    here = node.get_namespace()
    found = {info.node_name for info in infos if info.node_namespace == here}
    missing = [f"{endpoint.topic_name}: {n}" for n in names if n not in found]
    if matched < len(infos):
        missing.append(f"{endpoint.topic_name}: a discovered {'reader' if writes else 'writer'}"
                       " is not matched yet")
    return missing
