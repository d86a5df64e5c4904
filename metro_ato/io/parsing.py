"""Text to parsed document (YAML or JSON), with one-line errors naming the origin.

Beyond syntax errors, the parsers raise on numbers too long to convert (Python's limit of
4300 digits for integers) and on nesting deeper than the interpreter's recursion limit;
both become DataFileError here, so a hostile or garbled text never escapes as a traceback.
"""
from __future__ import annotations

import json
from typing import Any

import yaml

from metro_ato.errors import DataFileError


def _too_deep(origin: str) -> DataFileError:
    return DataFileError(origin, "<document>", "<nested too deeply>",
                         "a document nested at most a few hundred levels")


def _bad_number(origin: str) -> DataFileError:
    return DataFileError(origin, "<document>", "<a number too long to read>",
                         "numbers of at most 4300 digits")


def parse_yaml(text: str, origin: str) -> Any:
    """YAML text as data, or a DataFileError naming `path` and where the text is bad."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"<line {mark.line + 1}, column {mark.column + 1}>" if mark else "<document>"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DataFileError(origin, where, f"<invalid YAML: {problem}>", "valid YAML") from None
    except RecursionError:
        raise _too_deep(origin) from None
    except ValueError:  # an integer of more than 4300 digits
        raise _bad_number(origin) from None


def parse_json(text: str, origin: str) -> Any:
    """JSON text as data, or a DataFileError naming `path` and where the text is bad."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFileError(origin, f"<line {exc.lineno}, column {exc.colno}>",
                            f"<invalid JSON: {exc.msg}>", "valid JSON") from None
    except RecursionError:
        raise _too_deep(origin) from None
    except ValueError:
        raise _bad_number(origin) from None
