"""The `offered_qos_profiles` channel metadata of a rosbag2 MCAP file, without rclpy.

rosbag2 (Jazzy, Kilted; bag metadata version >= 9) writes the QoS profiles the publishers of a
topic offered as a YAML sequence, one mapping per publisher, in this key order:

    - history: keep_last
      depth: 1
      reliability: reliable
      durability: transient_local
      deadline:
        sec: 9223372036
        nsec: 854775807
      lifespan: {sec, nsec}
      liveliness: automatic
      liveliness_lease_duration: {sec, nsec}
      avoid_ros_namespace_conventions: false

Policies are rmw's short strings; durations are rmw_time_t. `9223372036 s 854775807 ns` is
RMW_DURATION_INFINITE, what the Fast DDS discovery reports for a default publisher. rosbag2
reads the strings back only while the optional `rosbag2` metadata record is absent or says
version >= 9; versions <= 8 wrote the enums as integers, which `parse_offered_qos` also reads.
Discovery does not carry history and depth (a recorder sees `unknown`, depth 0), so a recorder
that knows the publisher's declared history writes it, and `replay_qos` picks what to offer on
replay (rosbag2's adapt_offer_to_recorded_offers).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import yaml

from metro_ato.errors import MetroAtoError, require

RELIABILITIES = ("reliable", "best_effort", "system_default", "best_available", "unknown")
DURABILITIES = ("volatile", "transient_local", "system_default", "best_available", "unknown")
HISTORIES = ("keep_last", "keep_all", "system_default", "unknown")
INFINITE_SEC, INFINITE_NSEC = 9223372036, 854775807   # RMW_DURATION_INFINITE
DEFAULT_REPLAY_DEPTH = 10   # rmw_qos_profile_default.depth, used when history is unknown

# rmw enum values, as bags of metadata version <= 8 stored them
_RELIABILITY_BY_INT = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                       4: "best_available"}
_DURABILITY_BY_INT = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
                      4: "best_available"}
_HISTORY_BY_INT = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_LIVELINESS = ("automatic", "manual_by_topic", "system_default", "best_available", "unknown")
_LIVELINESS_BY_INT = {0: "system_default", 1: "automatic", 2: "manual_by_node",
                      3: "manual_by_topic", 4: "unknown", 5: "best_available"}
_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
         "liveliness_lease_duration", "avoid_ros_namespace_conventions")


@dataclass(frozen=True)
class QosSpec:
    """The QoS policies that decide what a subscriber receives (rmw names, lower case)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    depth: int = 10
    history: str = "keep_last"

    def __post_init__(self) -> None:
        owner = "QosSpec"
        require(self.reliability in RELIABILITIES, "reliability", self.reliability,
                f"one of {', '.join(RELIABILITIES)}", owner)
        require(self.durability in DURABILITIES, "durability", self.durability,
                f"one of {', '.join(DURABILITIES)}", owner)
        require(self.history in HISTORIES, "history", self.history,
                f"one of {', '.join(HISTORIES)}", owner)
        require(isinstance(self.depth, int) and not isinstance(self.depth, bool)
                and 0 <= self.depth < 2**31, "depth", self.depth,
                "an integer in [0, 2^31)", owner)
        require(self.history != "keep_last" or self.depth >= 1, "depth", self.depth,
                ">= 1 with history keep_last", owner)

    @property
    def latched(self) -> bool:
        """Late subscribers get the last messages (reliable + transient local)."""
        return self.durability == "transient_local"

    @classmethod
    def from_rmw(cls, reliability: int | str, durability: int | str, depth: int,
                 history: int | str) -> "QosSpec":
        """From rmw enum values (rclpy's ReliabilityPolicy etc. are IntEnums of them) or names;
        e.g. `QosSpec.from_rmw(q.reliability, q.durability, q.depth, q.history)`."""
        def name(value: int | str, by_int: dict[int, str], field: str) -> str:
            if isinstance(value, str):
                return value.lower()
            if isinstance(value, int) and value in by_int:
                return by_int[int(value)]
            raise MetroAtoError(f"QoS {field} = {value!r} is not allowed: expected an rmw enum "
                                f"value in {sorted(by_int)} or one of the names")
        return cls(name(reliability, _RELIABILITY_BY_INT, "reliability"),
                   name(durability, _DURABILITY_BY_INT, "durability"), int(depth),
                   name(history, _HISTORY_BY_INT, "history"))

    @property
    def rmw_values(self) -> tuple[int, int, int, int]:
        """(reliability, durability, depth, history) as rmw enum values, for rclpy's
        QoSProfile(reliability=..., durability=..., depth=..., history=...)."""
        def value(name: str, by_int: dict[int, str]) -> int:
            return next(k for k, v in by_int.items() if v == name)
        return (value(self.reliability, _RELIABILITY_BY_INT),
                value(self.durability, _DURABILITY_BY_INT), self.depth,
                value(self.history, _HISTORY_BY_INT))


def _dump_duration(key: str, sec: int, nsec: int) -> list[str]:
    return [f"  {key}:", f"    sec: {sec}", f"    nsec: {nsec}"]


def format_offered_qos(profiles: Iterable[QosSpec]) -> str:
    """The `offered_qos_profiles` YAML rosbag2 writes for these publisher profiles."""
    profiles = list(profiles)
    for index, profile in enumerate(profiles):
        if not isinstance(profile, QosSpec):
            raise MetroAtoError(f"offered QoS profile [{index}] = {profile!r} is not allowed: "
                                "expected a QosSpec")
    if not profiles:
        return "[]"
    lines: list[str] = []
    for profile in profiles:
        lines.append(f"- history: {profile.history}")
        lines.append(f"  depth: {profile.depth}")
        lines.append(f"  reliability: {profile.reliability}")
        lines.append(f"  durability: {profile.durability}")
        lines += _dump_duration("deadline", INFINITE_SEC, INFINITE_NSEC)
        lines += _dump_duration("lifespan", INFINITE_SEC, INFINITE_NSEC)
        lines.append("  liveliness: automatic")
        lines += _dump_duration("liveliness_lease_duration", INFINITE_SEC, INFINITE_NSEC)
        lines.append("  avoid_ros_namespace_conventions: false")
    return "\n".join(lines)


def _policy(entry: dict, key: str, by_int: dict[int, str], allowed: Sequence[str],
            where: str) -> str:
    value = entry.get(key)
    if isinstance(value, int) and not isinstance(value, bool) and value in by_int:
        value = by_int[value]
    if not isinstance(value, str) or value not in allowed:
        raise MetroAtoError(f"{where}: field '{key}': {value!r} is not allowed: expected one "
                            f"of {', '.join(allowed)}")
    return value


def _check_duration(entry: dict, key: str, where: str) -> None:
    value = entry.get(key)
    ok = (isinstance(value, dict) and all(isinstance(value.get(k), int)
                                          and not isinstance(value.get(k), bool)
                                          and value.get(k) >= 0 for k in ("sec", "nsec")))
    if not ok:
        raise MetroAtoError(f"{where}: field '{key}': {value!r} is not allowed: expected "
                            "{sec: int >= 0, nsec: int >= 0}")


def parse_offered_qos(text: str, where: str = "offered_qos_profiles") -> tuple[QosSpec, ...]:
    """The profiles in an `offered_qos_profiles` YAML (string or integer enums); '' -> ()."""
    if not isinstance(text, str):
        raise MetroAtoError(f"{where}: {text!r} is not allowed: expected a YAML string")
    if not text.strip():
        return ()
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise MetroAtoError(f"{where}: not valid YAML: {error}") from None
    if document is None:
        return ()
    if not isinstance(document, list):
        raise MetroAtoError(f"{where}: {document!r} is not allowed: expected a YAML sequence "
                            "of QoS profiles")
    profiles = []
    for index, entry in enumerate(document):
        at = f"{where}[{index}]"
        if not isinstance(entry, dict):
            raise MetroAtoError(f"{at}: {entry!r} is not allowed: expected a mapping")
        missing = [key for key in _KEYS if key not in entry]
        if missing:
            raise MetroAtoError(f"{at}: missing field(s) {', '.join(missing)} (rosbag2 "
                                f"requires all of {', '.join(_KEYS)})")
        history = _policy(entry, "history", _HISTORY_BY_INT, HISTORIES, at)
        reliability = _policy(entry, "reliability", _RELIABILITY_BY_INT, RELIABILITIES, at)
        durability = _policy(entry, "durability", _DURABILITY_BY_INT, DURABILITIES, at)
        _policy(entry, "liveliness", _LIVELINESS_BY_INT, _LIVELINESS + ("manual_by_node",), at)
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            _check_duration(entry, key, at)
        depth = entry["depth"]
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
            raise MetroAtoError(f"{at}: field 'depth': {depth!r} is not allowed: expected an "
                                "integer >= 0")
        if history == "keep_last" and depth == 0:
            history = "unknown"   # what rosbag2 itself would replace by its default history
        profiles.append(QosSpec(reliability, durability, depth, history))
    return tuple(profiles)


def replay_qos(profiles: Sequence[QosSpec]) -> QosSpec:
    """The profile a replayer offers for a topic, from the recorded publishers' offers.

    Like rosbag2: when all offers agree on reliability and durability, offer those (so latched
    topics stay TRANSIENT_LOCAL); otherwise, or with no offer, the default reliable/volatile.
    History is keep_last with the largest recorded depth (10 when none was known).
    """
    depths = [p.depth for p in profiles if p.history == "keep_last" and p.depth > 0]
    depth = max(depths) if depths else DEFAULT_REPLAY_DEPTH
    agreed = {(p.reliability, p.durability) for p in profiles}
    if len(agreed) == 1:
        reliability, durability = agreed.pop()
        if reliability in ("reliable", "best_effort") and durability in ("volatile",
                                                                          "transient_local"):
            return QosSpec(reliability, durability, depth, "keep_last")
    return QosSpec("reliable", "volatile", depth, "keep_last")
