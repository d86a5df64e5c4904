"""`ros2msg` schemas and type hashes of ROS 2 message types, read from the installed `.msg` files.

rosbag2 stores one schema per type: the type's `.msg` text, then every type it depends on
(recursively, each once) as a line of 80 `=`, a line `MSG: pkg/Type`, and that type's text. The
dependencies of one definition are visited in sorted order, depth first, as rosbag2's local
message definition source does. The PyPI wheels install `share/<pkg>/msg/<Type>.msg` and, beside
it, `<Type>.json` whose `type_hashes` holds the `RIHS01_...` hash that rosbag2 writes as the
channel's `topic_type_hash`.

The share directory is found from the installed location of the package's Python module and
`sys.prefix` (never through ament_index, which finds pip-installed packages only when
AMENT_PREFIX_PATH includes the venv).
"""
from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from metro_ato.errors import MetroAtoError
from metro_ato.names import did_you_mean

SCHEMA_ENCODING = "ros2msg"
DELIMITER = "=" * 80
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
_MAX_DEPTH = 50


@dataclass(frozen=True)
class TypeDefinition:
    """Everything a recorder writes about one message type."""

    type_name: str       # canonical `pkg/msg/Type`, the schema name rosbag2 writes
    schema_text: str     # the full `ros2msg` text with every nested type
    type_hash: str       # `RIHS01_...` from `<Type>.json`
    msg_path: Path | None   # the root `.msg` file (None: taken from a recording)
    dependencies: tuple[str, ...]  # nested types in the order they appear, as `pkg/Type`

    @property
    def schema_encoding(self) -> str:
        return SCHEMA_ENCODING

    @property
    def schema_data(self) -> bytes:
        return self.schema_text.encode("utf-8")


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """`pkg/msg/Type` or `pkg/Type` -> (pkg, 'msg', Type); MetroAtoError for anything else."""
    match = _TYPE_NAME.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise MetroAtoError(
            f"message type {type_name!r} is not allowed: expected 'package/msg/Type' "
            "(e.g. 'std_msgs/msg/Float64MultiArray')")
    package, interface, name = match.group(1), match.group(2) or "msg", match.group(3)
    if interface != "msg":
        raise MetroAtoError(
            f"message type {type_name!r} is not allowed: only message types ('{package}/msg/"
            f"{name}') can be recorded, not '{interface}'")
    return package, interface, name


def canonical_type_name(type_name: str) -> str:
    """`std_msgs/String` -> `std_msgs/msg/String`."""
    package, interface, name = split_type_name(type_name)
    return f"{package}/{interface}/{name}"


def share_directory_candidates(package: str) -> list[Path]:
    """Where `share/<package>` may be: beside the package's module, then sys.prefix."""
    roots: list[Path] = []
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None:
        locations = list(spec.submodule_search_locations or [])
        if spec.origin and spec.origin not in ("built-in", "frozen", "namespace"):
            locations.append(str(Path(spec.origin).parent))
        for location in locations:
            # <prefix>/lib/pythonX.Y/site-packages/<package> -> <prefix>
            roots.extend(Path(location).resolve().parents[:5])
    roots.extend(Path(p) for p in (sys.prefix, sys.base_prefix))
    roots.extend(Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p)
    seen: list[Path] = []
    for root in roots:
        candidate = root / "share" / package
        if candidate not in seen:
            seen.append(candidate)
    return seen


@lru_cache(maxsize=None)
def find_interface_directory(package: str, interface: str = "msg") -> Path:
    """The installed `share/<package>/<interface>` directory; MetroAtoError when missing."""
    candidates = share_directory_candidates(package)
    for candidate in candidates:
        if (candidate / interface).is_dir():
            return candidate / interface
    looked = ", ".join(str(c / interface) for c in candidates[:6])
    raise MetroAtoError(
        f"unknown message package {package!r}: no {interface}/ directory in {looked} "
        f"(is the wheel providing {package} installed in this environment?)")


def find_msg_file(type_name: str) -> Path:
    """The `.msg` file of `type_name`; the error lists the package's types and the closest."""
    package, interface, name = split_type_name(type_name)
    directory = find_interface_directory(package, interface)
    path = directory / f"{name}.msg"
    if path.is_file():
        return path
    known = sorted(p.stem for p in directory.glob("*.msg"))
    hint = did_you_mean(name, known, render=lambda n: f"'{package}/{interface}/{n}'")
    raise MetroAtoError(
        f"unknown message type {type_name!r}: {directory} has no {name}.msg{hint} "
        f"(known: {', '.join(known)})")


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of one `.msg` text as `pkg/Type`, sorted, each once."""
    found: set[str] = set()
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        field_type = re.split(r"[\s\[<]", stripped, maxsplit=1)[0]
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def read_type_hash(type_name: str) -> str:
    """The `RIHS01_...` hash of `type_name` from the `<Type>.json` beside its `.msg` file."""
    canonical = canonical_type_name(type_name)
    json_path = find_msg_file(canonical).with_suffix(".json")
    try:
        document = json.loads(json_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MetroAtoError(
            f"{json_path}: missing: the type hash of {canonical} is read from this file "
            "(installed by ROS 2 Iron and newer)") from None
    except (OSError, ValueError) as error:
        raise MetroAtoError(f"{json_path}: not readable as JSON: {error}") from None
    entries = document.get("type_hashes") if isinstance(document, dict) else None
    for entry in entries if isinstance(entries, list) else []:
        if isinstance(entry, dict) and entry.get("type_name") == canonical:
            value = entry.get("hash_string")
            if isinstance(value, str) and re.fullmatch(r"RIHS01_[0-9a-f]{64}", value):
                return value
            raise MetroAtoError(
                f"{json_path}: field 'type_hashes[{canonical}].hash_string': {value!r} is not "
                "allowed: expected 'RIHS01_' followed by 64 hex digits")
    raise MetroAtoError(
        f"{json_path}: field 'type_hashes': no entry for {canonical}")


@lru_cache(maxsize=None)
def type_definition(type_name: str) -> TypeDefinition:
    """The rosbag2 `ros2msg` schema text and type hash of `type_name` (cached)."""
    canonical = canonical_type_name(type_name)
    root_path = find_msg_file(canonical)
    seen: set[str] = set()
    order: list[str] = []

    def expand(name: str, path: Path, depth: int) -> str:
        if depth > _MAX_DEPTH:
            raise MetroAtoError(f"{canonical}: nested types deeper than {_MAX_DEPTH} levels")
        text = path.read_text(encoding="utf-8")
        parts = [text]
        for dependency in msg_dependencies(text, split_type_name(name)[0]):
            if dependency in seen:
                continue
            seen.add(dependency)
            order.append(dependency)
            try:
                dependency_path = find_msg_file(dependency)
            except MetroAtoError as error:
                raise MetroAtoError(f"{canonical}: nested type {dependency!r} (in {path}): "
                                    f"{error}") from None
            parts.append(f"\n{DELIMITER}\nMSG: {dependency}\n")
            parts.append(expand(dependency, dependency_path, depth + 1))
        return "".join(parts)

    schema_text = expand(canonical, root_path, 0)
    return TypeDefinition(canonical, schema_text, read_type_hash(canonical), root_path,
                          tuple(order))
