"""Names chosen from a known set: the one "did you mean" every registry and catalog uses."""
from __future__ import annotations

import difflib
from typing import Iterable


def closest_name(name: str, known: Iterable[str]) -> str | None:
    """The known name closest to `name`, or None when none is close."""
    known = list(known)
    close = difflib.get_close_matches(str(name), known, n=1)
    if close:
        return close[0]
    # a part of a long name ('beijing' for 'ttobench:CN_Beijing_Subway')
    part = str(name).lower()
    containing = [k for k in known if part and part in k.lower()]
    return containing[0] if containing else None


def did_you_mean(name: str, known: Iterable[str], render=repr) -> str:
    """' (did you mean 'x'?)' for the closest known name, '' when none is close."""
    close = closest_name(name, known)
    return f" (did you mean {render(close)}?)" if close is not None else ""


def one_of(name: str, known: Iterable[str]) -> str:
    """'one of a, b, c (did you mean 'b'?)': the allowed part of an unknown-name error."""
    known = list(known)
    return "one of " + ", ".join(known) + did_you_mean(name, known)
