"""Injected dwell extensions of a service: given ('STOP:SECONDS,...') or at random (seeded).

STOP is the service's departure number: 0 the first stop, 1 the next one, ... over every
journey of the service (a departure numbered past the service's last is an error once the
schedule is known). A random extension lengthens a share of the departures after the first by
a uniform amount in (0, max_s].
"""
from __future__ import annotations

import math

import numpy as np

from metro_ato.errors import ParameterError

MAX_EXTENSION_S = 3600.0


def parse_extensions(text: str, field: str = "dwell_extensions") -> dict[int, float]:
    """{departure number: seconds} of 'STOP:SECONDS,...' ('' = none)."""
    out: dict[int, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        stop, sep, seconds = part.partition(":")
        try:
            index, value = int(stop), float(seconds)
        except ValueError:
            index, value = -1, math.nan
        if not sep or index < 0 or not (math.isfinite(value) and 0.0 < value <= MAX_EXTENSION_S):
            raise ParameterError(field, part, "STOP:SECONDS with STOP a departure number >= 0 "
                                 f"and SECONDS in (0, {MAX_EXTENSION_S:g}], e.g. 4:20")
        out[index] = out.get(index, 0.0) + value
    return out


def random_extensions(departures: int, share: float, max_s: float, seed: int) -> dict[int, float]:
    """{departure: seconds} for a `share` of departures 1..departures-1, seeded."""
    if share <= 0.0 or max_s <= 0.0 or departures < 2:
        return {}
    rng = np.random.default_rng([int(seed), 14])
    chosen = rng.random(departures - 1) < share
    seconds = max_s * (1.0 - rng.random(departures - 1))   # in (0, max_s]
    return {i + 1: float(seconds[i]) for i in np.flatnonzero(chosen)}


def check_extensions(extensions: dict[int, float], departures: int) -> None:
    """Raise naming the first departure number past the service's last."""
    for index in sorted(extensions):
        if index >= departures:
            raise ParameterError("dwell_extensions", f"{index}:{extensions[index]:g}",
                                 f"a departure number in [0, {departures - 1}] (the service "
                                 f"has {departures} departures)")
