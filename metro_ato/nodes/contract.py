"""The topic contract (msg_config/topics.yaml): names, types, QoS, publishers, table layouts."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import yaml

from metro_ato.errors import DataFileError
from metro_ato.recording.qos import QosSpec


def contract_path() -> Path:
    """msg_config/topics.yaml in the source tree, or as installed by setup.py data_files."""
    here = Path(__file__).resolve()
    for base in (here.parents[2], Path(str(resources.files("metro_ato"))).parent):
        candidate = base / "msg_config" / "topics.yaml"
        if candidate.is_file():
            return candidate
    import sys
    installed = Path(sys.prefix) / "share" / "metro_ato" / "msg_config" / "topics.yaml"
    if installed.is_file():
        return installed
    raise DataFileError("msg_config/topics.yaml", "<file>", "<not found>",
                        "the topic contract beside the package or in share/metro_ato")


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the contract: name, type, QoS, publisher, subscribers, fields."""
    name: str              # relative (no leading slash) or absolute
    type_name: str         # e.g. std_msgs/msg/Float64MultiArray
    qos_name: str
    qos: QosSpec
    publisher: str
    subscribers: tuple[str, ...] = ()
    fields: tuple[str, ...] = ()


@lru_cache(maxsize=1)
def load_contract() -> dict[str, TopicSpec]:
    """Every topic of msg_config/topics.yaml, by name."""
    path = contract_path()
    doc = yaml.safe_load(path.read_text())
    qos = {name: QosSpec(**spec) for name, spec in doc["qos"].items()}
    topics = {}
    for name, spec in doc["topics"].items():
        if spec["qos"] not in qos:
            raise DataFileError(str(path), f"topics.{name}.qos", spec["qos"],
                                "one of " + ", ".join(qos))
        topics[name] = TopicSpec(name=name, type_name=spec["type"], qos_name=spec["qos"],
                                 qos=qos[spec["qos"]], publisher=spec["publisher"],
                                 subscribers=tuple(spec.get("subscribers", ())),
                                 fields=tuple(spec.get("fields", ())))
    return topics


def topic(name: str) -> TopicSpec:
    """The contract's entry for `name`, or a clear error listing the topics."""
    contract = load_contract()
    if name not in contract:
        raise KeyError(f"topic {name!r} is not in the contract; known: {', '.join(contract)}")
    return contract[name]
