"""The run id every message of a run carries, so that no node acts on another run's messages.

The launcher draws one random id per run and hands it to every node (parameter `run_id`). It
travels in the message itself (the FastDDS build of the wheels has no DDS security, and
EventsExecutor callbacks get no publisher id cheaply):
- tables (Float64MultiArray): the label of the rows dimension, `rows@<id>`;
- JSON strings (statuses, events, the departure): the key `run_id`;
- YAML documents (line, train): a first line `# run_id: <id>`.
A node with a run id ignores every message without it (`ForeignMessage`), counts them and
reports each foreign source once. The id separates runs and stray publishers; it is not a
secret (anyone on the domain can read it), so it does not authenticate a deliberate forger.
Imports no rclpy.
"""
from __future__ import annotations

import re
import secrets

from metro_ato.errors import MessageError, MetroAtoError

ROWS_LABEL = "rows"
_ID = re.compile(r"[0-9a-f]{16}\Z")
_DOC_HEADER = "# run_id: "


class ForeignMessage(MessageError):
    """A message of another run (or of a publisher that is in no run) on a run's topic."""

    def __init__(self, topic: str, run_id: str | None) -> None:
        self.topic, self.run_id = topic, run_id
        super().__init__(f"{topic}: a message of {describe(run_id)} is not this run's")


def describe(run_id: str | None) -> str:
    return f"run {run_id}" if run_id else "no run (it carries no run id)"


def new_run_id() -> str:
    """A fresh random run id: 16 hex digits."""
    return secrets.token_hex(8)


def check_run_id(value: str) -> str:
    """`value` when it is a run id ('' or 16 lower-case hex digits), else a MetroAtoError."""
    if value and not _ID.match(value):
        raise MetroAtoError(f"run_id = {value!r} is not allowed: expected 16 hex digits "
                            "(0-9, a-f) or '' (accept any run)")
    return value


def rows_label(run_id: str) -> str:
    """The label of a table's rows dimension for `run_id`."""
    return f"{ROWS_LABEL}@{run_id}" if run_id else ROWS_LABEL


def run_id_of_rows_label(label: str) -> str | None:
    """The run id in a rows label; None for a plain 'rows' (or anything else)."""
    if label.startswith(ROWS_LABEL + "@"):
        return label[len(ROWS_LABEL) + 1:]
    return None


def is_rows_label(label: str) -> bool:
    return label == ROWS_LABEL or label.startswith(ROWS_LABEL + "@")


def with_document_header(text: str, run_id: str) -> str:
    """A YAML document headed by its run id (a comment: any YAML reader ignores it)."""
    return f"{_DOC_HEADER}{run_id}\n{text}" if run_id else text


def run_id_of_document(text: str) -> str | None:
    first = text.split("\n", 1)[0]
    return first[len(_DOC_HEADER):].strip() if first.startswith(_DOC_HEADER) else None


def accepts(own: str, found: str | None) -> bool:
    """A node of run `own` acts on a message of `found` ('' own: any run)."""
    return not own or found == own
