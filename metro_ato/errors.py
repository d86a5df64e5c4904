"""The project's exception tree. Messages say what, where, and what is allowed."""
from __future__ import annotations

from typing import Any


class MetroAtoError(Exception):
    """Base class of every error metro_ato raises on purpose."""


class ParameterError(MetroAtoError, ValueError):
    """An invalid parameter of a core object (dataclass field, function argument)."""

    def __init__(self, field: str, value: Any, allowed: str, owner: str = "") -> None:
        self.field, self.value, self.allowed, self.owner = field, value, allowed, owner
        where = f"{owner}.{field}" if owner else field
        super().__init__(f"{where} = {value!r} is not allowed: expected {allowed}")

    def __reduce__(self) -> tuple:  # re-raised from a worker process with its own fields
        return type(self), (self.field, self.value, self.allowed, self.owner)


class DataFileError(MetroAtoError, ValueError):
    """A bad line or train file: names the file, the field, the value and what is allowed."""

    def __init__(self, path: str, field: str, value: Any, allowed: str) -> None:
        self.path, self.field, self.value, self.allowed = path, field, value, allowed
        shown = value if isinstance(value, str) and value.startswith("<") else repr(value)
        super().__init__(f"{path}: field '{field}': {shown} is not allowed: expected {allowed}")

    def __reduce__(self) -> tuple:
        return type(self), (self.path, self.field, self.value, self.allowed)


class MessageError(MetroAtoError):
    """A received message that does not follow the topic contract."""


class InfeasibleError(MetroAtoError):
    """A request the train cannot meet (e.g. a trip time below the minimum running time)."""


def require(condition: bool, field: str, value: Any, allowed: str, owner: str = "") -> None:
    """Raise ParameterError unless `condition` holds."""
    if not condition:
        raise ParameterError(field, value, allowed, owner)
