"""Does a reference profile belong to the line data at hand? Checked before a departure and
before a controller tracks it: a profile planned for another interval (stale after the line
data changed, or simply wrong) must not drive the train."""
from __future__ import annotations

from metro_ato.model.line import Line
from metro_ato.profile import SpeedProfile

POSITION_TOLERANCE_M = 0.5


def profile_mismatch(profile: SpeedProfile, line: Line) -> str | None:
    """None when `profile` runs from the line's first to its last station and ends at rest,
    else what is wrong, for a log line or a status message."""
    start_m, stop_m = line.stations[0].position_m, line.stations[-1].position_m
    s0, s1 = float(profile.s_m[0]), float(profile.s_m[-1])
    if abs(s0 - start_m) > POSITION_TOLERANCE_M or abs(s1 - stop_m) > POSITION_TOLERANCE_M:
        return (f"the profile runs from {s0:.1f} m to {s1:.1f} m, the line's interval from "
                f"{start_m:.1f} m to {stop_m:.1f} m (allowed: within "
                f"{POSITION_TOLERANCE_M:g} m)")
    if float(profile.v_mps[-1]) > 0.2:
        return f"the profile ends at {float(profile.v_mps[-1]):.2f} m/s, not at rest"
    return None


def departure_blocker(line: Line | None,
                      profile: SpeedProfile | None) -> tuple[str | None, str | None]:
    """(what the departure of a single trip still waits for, why it refuses the profile at
    hand): both None when the train may leave."""
    if line is None or profile is None:
        return ("line data" if line is None else "a profile"), None
    return None, profile_mismatch(profile, line)
