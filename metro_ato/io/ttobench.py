"""TTOBench track and train JSON (nuorail/ttobench, BSD-2; formats in data/ttobench/*/README.md).

Quantities come as {"unit": ..., "value": ...} or {"units": {...}, "values": [...]}; each unit
is checked against the ones this loader knows and converted to SI. Section lists give section
starts; the last section ends at the last stop.
"""
from __future__ import annotations

from typing import Any

from metro_ato.errors import DataFileError
from metro_ato.io.fields import (MAX_LINE_LENGTH_M, Fields, check_number, check_train_size,
                                 unit_table)
from metro_ato.model.energy import TractionChain
from metro_ato.model.envelope import PowerLimitedEnvelope
from metro_ato.model.line import CurveSection, Line, PiecewiseConstant, Station, Tunnel
from metro_ato.model.vehicle import DavisResistance, EmergencyBrake, Vehicle

MAX_GRADIENT_PERMILLE = 100.0
_SPEED = {"km/h": 1 / 3.6, "m/s": 1.0}
_FORCE = {"kN": 1000.0, "N": 1.0}
_POWER = {"kW": 1000.0, "W": 1.0, "MW": 1e6}


def _quantity(doc: Fields, key: str, units: dict[str, float], default: Any = None,
              **bounds: Any) -> float | None:
    if not doc.has(key):
        if default is None:
            raise doc.error(key, "<missing>", "a value (the field is required)")
        return default
    q = doc.sub(key)
    q.only(("unit", "value"))
    unit = q.choice("unit", units)
    return q.number("value", **bounds) * units[unit]


def _table(doc: Fields, key: str, columns: dict[str, dict[str, float]],
           infinite: tuple[str, ...] = ()) -> list[list[float]]:
    """A {"units": {col: unit}, "values": [[...], ...]} table converted to SI by column.
    Only the columns in `infinite` (curve radii) may say "infinity"."""
    def cell(name: str, value: Any, factor: float, column: str) -> float:
        if column in infinite and isinstance(value, str) and value.strip().lower() in (
                "infinity", "inf", "-inf", "-infinity"):
            return float("-inf") if value.strip().startswith("-") else float("inf")
        return check_number(doc.path, name, value) * factor
    return unit_table(doc, key, columns, cell)


def _starts(doc: Fields, key: str, rows: list[list[float]], length_m: float) -> None:
    if not rows:
        raise doc.error(key, [], "at least one section")
    if rows[0][0] != 0.0:
        raise doc.error(f"{key}.values[0][0]", rows[0][0], "0 (the first section starts at 0)")
    for i in range(1, len(rows)):
        if rows[i][0] <= rows[i - 1][0]:
            raise doc.error(f"{key}.values[{i}][0]", rows[i][0],
                            f"a position > {rows[i - 1][0]:g} (positions strictly increasing)")
    if rows[-1][0] >= length_m:
        raise doc.error(f"{key}.values[{len(rows) - 1}][0]", rows[-1][0],
                        f"a position < the track length {length_m:g} m (the last stop)")


def _metadata(doc: Fields) -> str:
    meta = doc.sub("metadata")
    return meta.string("id")


def track_from_document(path: str, data: Any) -> Line:
    """A whole TTOBench track as a Line, its stops as stations."""
    doc = Fields(path, data)
    doc.only(("metadata", "altitude", "stops", "speed limits", "gradients", "curvatures",
              "tunnels", "ETCS braking data"))
    name = _metadata(doc)
    stops_doc = doc.sub("stops")
    stops_doc.only(("unit", "values"))
    stops_doc.choice("unit", ["m"])
    stops = [check_number(path, f"stops.values[{i}]", v)
             for i, v in enumerate(stops_doc.items("values"))]
    if len(stops) < 2:
        raise doc.error("stops.values", stops, "at least two stops")
    if stops[0] != 0.0:
        raise doc.error("stops.values[0]", stops[0], "0 (the first stop is the track origin)")
    for i in range(1, len(stops)):
        if stops[i] <= stops[i - 1]:
            raise doc.error(f"stops.values[{i}]", stops[i],
                            f"a position > {stops[i - 1]:g} (stops strictly increasing)")
    length = stops[-1]
    if length > MAX_LINE_LENGTH_M:
        raise doc.error(f"stops.values[{len(stops) - 1}]", length,
                        f"a track of at most {MAX_LINE_LENGTH_M:g} m (split longer lines)")
    limits = _table(doc, "speed limits", {"position": {"m": 1.0}, "velocity": _SPEED})
    _starts(doc, "speed limits", limits, length)
    for i, (_, v) in enumerate(limits):
        if v <= 0:
            raise doc.error(f"speed limits.values[{i}][1]", v * 3.6, "a speed limit > 0")
    if doc.has("gradients"):
        grads = _table(doc, "gradients", {"position": {"m": 1.0}, "slope": {"permil": 1.0}})
        _starts(doc, "gradients", grads, length)
    else:
        grads = [[0.0, 0.0]]
    for i, (_, g) in enumerate(grads):
        if abs(g) > MAX_GRADIENT_PERMILLE:
            raise doc.error(f"gradients.values[{i}][1]", g,
                            f"a gradient within +-{MAX_GRADIENT_PERMILLE:g} per mille")
    curves = []
    if doc.has("curvatures"):
        rows = _table(doc, "curvatures", {"position": {"m": 1.0}, "radius at start": {"m": 1.0},
                                          "radius at end": {"m": 1.0}},
                      infinite=("radius at start", "radius at end"))
        _starts(doc, "curvatures", rows, length)
        for i, (pos, r0, r1) in enumerate(rows):
            if r0 == 0 or r1 == 0:
                raise doc.error(f"curvatures.values[{i}]", [pos, r0, r1],
                                "non-zero radii (or 'infinity' for straight track)")
            end = rows[i + 1][0] if i + 1 < len(rows) else length
            curves.append(CurveSection(pos, end, r0, r1))
    tunnels = []
    if doc.has("tunnels"):
        rows = _table(doc, "tunnels", {"position": {"m": 1.0}, "length": {"m": 1.0},
                                       "cross section": {"m^2": 1.0}})
        for i, (pos, tlen, area) in enumerate(rows):
            if tlen < 0 or pos < 0 or pos + tlen > length or area <= 0:
                raise doc.error(f"tunnels.values[{i}]", [pos, tlen, area],
                                f"a tunnel within [0, {length:g}] m with length >= 0 and "
                                "cross section > 0")
            if i and pos <= rows[i - 1][0]:
                raise doc.error(f"tunnels.values[{i}][0]", pos, "positions strictly increasing")
            tunnels.append(Tunnel(pos, tlen, area))
    stations = tuple(Station(f"stop {i}", s) for i, s in enumerate(stops))
    return Line(
        name=name, length_m=length,
        gradients_permille=PiecewiseConstant(tuple(r[0] for r in grads),
                                             tuple(r[1] for r in grads)),
        speed_limits_mps=PiecewiseConstant(tuple(r[0] for r in limits),
                                           tuple(r[1] for r in limits)),
        stations=stations, curves=tuple(curves), tunnels=tuple(tunnels),
        source=f"TTOBench {path}")


def train_from_document(path: str, data: Any, regenerative_braking: bool = True) -> Vehicle:
    """A TTOBench train. Braking = regenerative (force and power limited, when enabled) plus
    pneumatic; `max acceleration/deceleration` limit the net acceleration."""
    doc = Fields(path, data)
    doc.only(("metadata", "num seats", "num coaches", "length", "mass", "rho",
              "max traction power", "max reg braking power", "max traction force",
              "max reg braking force", "max pn braking force", "max acceleration",
              "max deceleration", "max speed", "rolling resistance r0", "rolling resistance r1",
              "rolling resistance r2", "efficiency traction", "efficiency reg brake",
              "tunnel resistance", "ETCS braking data"))
    name = _metadata(doc)
    mass = _quantity(doc, "mass", {"kg": 1.0, "t": 1000.0}, low=0.0, strict_low=True)
    length = (_quantity(doc, "length", {"m": 1.0}, low=0.0, strict_low=True)
              if doc.has("length") else None)  # unknown: no train-length buffers
    rho = _quantity(doc, "rho", {"%": 0.01, "-": 1.0}, default=0.0, low=0.0, high=99.0)
    top = _quantity(doc, "max speed", _SPEED, low=0.0, strict_low=True)
    check_train_size(doc.error, "max speed.value", doc.raw("max speed").get("value"), top,
                     "mass.value", doc.raw("mass").get("value"), mass)
    traction = PowerLimitedEnvelope(
        max_force_n=_quantity(doc, "max traction force", _FORCE, low=0.0, strict_low=True),
        max_power_w=_quantity(doc, "max traction power", _POWER, low=0.0, strict_low=True),
        top_speed_mps=top)
    pn = _quantity(doc, "max pn braking force", _FORCE, default=0.0, low=0.0)
    reg_force = _quantity(doc, "max reg braking force", _FORCE, low=0.0)
    reg_power = _quantity(doc, "max reg braking power", _POWER, low=0.0)
    if not regenerative_braking:
        reg_force = reg_power = 0.0
    if reg_force + pn <= 0.0:
        raise doc.error("max pn braking force", pn, "a braking force > 0 (none is left)")
    braking = PowerLimitedEnvelope(max_force_n=reg_force, max_power_w=reg_power,
                                   top_speed_mps=top, extra_force_n=pn)
    davis = DavisResistance(
        _quantity(doc, "rolling resistance r0", _FORCE, low=0.0),
        _quantity(doc, "rolling resistance r1", {"kN/(km/h)": 3.6e3, "N/(m/s)": 1.0}, low=0.0),
        _quantity(doc, "rolling resistance r2", {"kN/(km/h)^2": 3.6 ** 2 * 1e3,
                                                 "N/(m/s)^2": 1.0}, low=0.0))
    eta_t, eta_b = (_quantity(doc, key, {"%": 0.01}, default=1.0, low=0.0, strict_low=True,
                              high=100.0)
                    for key in ("efficiency traction", "efficiency reg brake"))
    # TTOBench gives no fade-out speed, auxiliary power or receptivity: the defaults of
    # model/energy.py (no auxiliaries and full receptivity, as ms-eetc models the supply).
    electrical = TractionChain(
        traction_efficiency=eta_t, regeneration_efficiency=eta_b,
        electric_brake=PowerLimitedEnvelope(max_force_n=reg_force, max_power_w=reg_power,
                                            top_speed_mps=top))
    limits = {}
    for key in ("max acceleration", "max deceleration"):
        if doc.has(key):
            limits[key] = _quantity(doc, key, {"m/s^2": 1.0}, low=0.0, strict_low=True)
    tunnel = []
    if doc.has("tunnel resistance"):
        rows = _table(doc, "tunnel resistance", {"cross section": {"m^2": 1.0},
                                                 "coefficient": {"kN/(km/h)^2": 3.6 ** 2 * 1e3}})
        for i, (area, coefficient) in enumerate(rows):
            if area <= 0 or coefficient < 0:
                raise doc.error(f"tunnel resistance.values[{i}]", [area, coefficient],
                                "a cross section > 0 m^2 and a coefficient >= 0")
        tunnel = [(a, c) for a, c in rows]
    # Without ETCS data the train has no separate emergency brake figure: the emergency brake
    # is its braking envelope (and `max deceleration`), which Vehicle.emergency_deceleration_mps2
    # applies; the declared rate is the envelope's peak so that it takes nothing away. The
    # stage times keep EmergencyBrake's defaults (docs/MODEL.md, safety section).
    peak = (reg_force + pn) / (mass * (1.0 + rho))
    brake = EmergencyBrake(deceleration_mps2=peak)
    if doc.has("ETCS braking data"):
        etcs = doc.sub("ETCS braking data")
        etcs.only(("A_brake_emergency", "A_brake_service", "K_dry_rst", "K_wet_rst",
                   "T_traction", "T_be", "T_bs", "v_uncertainty"))
        rows = _table(etcs, "A_brake_emergency", {"velocity": _SPEED,
                                                  "deceleration": {"m/s^2": 1.0}})
        if not rows:
            raise etcs.error("A_brake_emergency.values", [], "at least one [velocity, "
                             "deceleration] row")
        k_dry = _quantity(etcs, "K_dry_rst", {"-": 1.0}, low=0.0, strict_low=True, high=1.0)
        table = tuple((v, d * k_dry) for v, d in rows)
        brake = EmergencyBrake(
            deceleration_mps2=min(d for _, d in table),
            traction_cutoff_s=_quantity(etcs, "T_traction", {"s": 1.0}, low=0.0),
            brake_build_up_s=_quantity(etcs, "T_be", {"s": 1.0}, low=0.0),
            deceleration_table=table)
    return Vehicle(name=name, mass_kg=mass, rotary_mass_factor=rho,
                   length_m=length, max_speed_mps=top, davis=davis,
                   traction=traction, braking=braking,
                   max_acceleration_mps2=limits.get("max acceleration"),
                   max_deceleration_mps2=limits.get("max deceleration"),
                   emergency_brake=brake, tunnel_resistance=tuple(tunnel),
                   source=f"TTOBench {path}", electrical=electrical)
