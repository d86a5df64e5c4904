"""The vehicle: mass, rotary mass, Davis resistance and force envelopes (paper Sec. 2, Eq. 1-6).

`m (1 + gamma) dv/dt = F_t(v) - F_b(v) - R_b(v) - R_c(x)` (Eq. 1); `gamma` is the rotary mass
coefficient; R_b = r0 + r1 v + r2 v^2 (Eq. 6, the paper's r1, r2, r3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from metro_ato.errors import ParameterError, require
from metro_ato.model.energy import TractionChain, electric_brake_force_n
from metro_ato.model.envelope import ForceEnvelope, check_envelope


def _finite_at_least(owner: str, name: str, value: float, low: float, strict: bool) -> None:
    ok = math.isfinite(value) and (value > low if strict else value >= low)
    require(ok, name, value, f"a finite number {'>' if strict else '>='} {low:g}", owner)


@dataclass(frozen=True)
class DavisResistance:
    """Basic running resistance R_b(v) = r0 + r1 v + r2 v^2 [N] with v in m/s (Eq. 6)."""

    r0_n: float
    r1_n_per_mps: float = 0.0
    r2_n_per_mps2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("r0_n", "r1_n_per_mps", "r2_n_per_mps2"):
            _finite_at_least("DavisResistance", name, getattr(self, name), 0.0, strict=False)

    def force_n(self, speed_mps: ArrayLike) -> np.ndarray:
        if isinstance(speed_mps, float):
            return self.r0_n + (self.r1_n_per_mps + self.r2_n_per_mps2 * speed_mps) * speed_mps
        v = np.asarray(speed_mps, dtype=float)
        return self.r0_n + self.r1_n_per_mps * v + self.r2_n_per_mps2 * v * v


@dataclass(frozen=True)
class EmergencyBrake:
    """What the EBI curve needs of the train (paper Sec. 4.1, Fig. 7).

    Stage 1 lasts `traction_cutoff_s` (transmission delay plus traction cut-off: the train keeps
    full traction), stage 2 `brake_build_up_s` (the brake builds up: the train coasts), stage 3
    brakes at `deceleration_mps2` (a guaranteed rate, before gradients) or, when the table
    `deceleration_table` of (speed m/s, deceleration m/s^2) is given, at its interpolated value.
    The paper gives no numbers; the defaults are typical metro values (1.0 s, 1.0 s, 1.0 m/s^2).
    These are the declared figures: what the limits and the ATP count on is
    `Vehicle.emergency_deceleration_mps2`, capped by the train's braking envelope.
    """

    deceleration_mps2: float = 1.0
    traction_cutoff_s: float = 1.0
    brake_build_up_s: float = 1.0
    deceleration_table: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        owner = "EmergencyBrake"
        _finite_at_least(owner, "deceleration_mps2", self.deceleration_mps2, 0.0, strict=True)
        _finite_at_least(owner, "traction_cutoff_s", self.traction_cutoff_s, 0.0, strict=False)
        _finite_at_least(owner, "brake_build_up_s", self.brake_build_up_s, 0.0, strict=False)
        table = self.deceleration_table
        if table:
            speeds = [p[0] for p in table]
            require(all(b > a for a, b in zip(speeds, speeds[1:])), "deceleration_table", table,
                    "strictly increasing speeds", owner)
            require(all(math.isfinite(d) and d > 0 for _, d in table), "deceleration_table",
                    table, "decelerations > 0", owner)

    def deceleration_at(self, speed_mps: ArrayLike) -> np.ndarray:
        v = np.asarray(speed_mps, dtype=float)
        if not self.deceleration_table:
            return np.full_like(v, self.deceleration_mps2)
        speeds, decels = zip(*self.deceleration_table)
        return np.interp(v, speeds, decels)


@dataclass(frozen=True)
class Vehicle:
    """A train as a single mass point (paper Sec. 2)."""

    name: str
    mass_kg: float
    rotary_mass_factor: float  # gamma in Eq. 1 [-]
    length_m: float | None  # None: unknown (no train-length buffers)
    max_speed_mps: float
    davis: DavisResistance
    traction: ForceEnvelope
    braking: ForceEnvelope
    max_acceleration_mps2: float | None = None  # limit on the net acceleration, when given
    max_deceleration_mps2: float | None = None  # limit on the net deceleration (> 0)
    emergency_brake: EmergencyBrake = field(default_factory=EmergencyBrake)
    # Extra aerodynamic resistance in tunnels: (cross section m^2, coefficient N/(m/s)^2).
    tunnel_resistance: tuple[tuple[float, float], ...] = ()
    source: str = ""
    electrical: TractionChain = field(default_factory=TractionChain)   # model/energy.py

    def __post_init__(self) -> None:
        owner = "Vehicle"
        _finite_at_least(owner, "mass_kg", self.mass_kg, 0.0, strict=True)
        if self.length_m is not None:
            _finite_at_least(owner, "length_m", self.length_m, 0.0, strict=True)
        _finite_at_least(owner, "max_speed_mps", self.max_speed_mps, 0.0, strict=True)
        _finite_at_least(owner, "rotary_mass_factor", self.rotary_mass_factor, 0.0, strict=False)
        require(self.rotary_mass_factor < 1.0, "rotary_mass_factor", self.rotary_mass_factor,
                "a fraction in [0, 1)", owner)
        for name in ("max_acceleration_mps2", "max_deceleration_mps2"):
            value = getattr(self, name)
            if value is not None:
                _finite_at_least(owner, name, value, 0.0, strict=True)
        for name in ("traction", "braking"):
            problem = check_envelope(getattr(self, name), self.max_speed_mps, name)
            if problem:
                raise ParameterError(name, type(getattr(self, name)).__name__, problem, owner)
        electric = self.electrical.electric_brake
        if electric is not None:
            problem = check_envelope(electric, self.max_speed_mps, "electric_brake")
            if problem:
                raise ParameterError("electrical.electric_brake", type(electric).__name__,
                                     problem, owner)

    @property
    def effective_mass_kg(self) -> float:
        """m (1 + gamma): the mass that accelerates, rotating parts included (Eq. 1)."""
        return self.mass_kg * (1.0 + self.rotary_mass_factor)

    def emergency_deceleration_mps2(self, speed_mps: ArrayLike) -> np.ndarray:
        """a_e(v), the emergency deceleration the safety limits and the ATP may count on
        (before gradients, Davis resistance ignored): the emergency brake's figure, never more
        than the braking envelope gives, F_b,max(v) / (m (1 + gamma)) (Eq. 4), nor more than
        `max_deceleration_mps2` when the train has one."""
        v = np.asarray(speed_mps, dtype=float)
        decel = np.minimum(self.emergency_brake.deceleration_at(v),
                           np.asarray(self.braking.force_n(v), dtype=float)
                           / self.effective_mass_kg)
        if self.max_deceleration_mps2 is not None:
            decel = np.minimum(decel, self.max_deceleration_mps2)
        return decel

    def electric_brake_force_n(self, speed_mps: ArrayLike) -> np.ndarray:
        """F_e(v): the regenerative part of the braking envelope (zero below fade-out)."""
        return electric_brake_force_n(self.electrical, self.braking, speed_mps)

    def tunnel_coefficient_n_per_mps2(self, cross_section_m2: float) -> float:
        """Tunnel resistance coefficient for a cross section, interpolated in the table."""
        if not self.tunnel_resistance:
            return 0.0
        sections, coefficients = zip(*sorted(self.tunnel_resistance))
        if not sections[0] <= cross_section_m2 <= sections[-1]:
            raise ParameterError(
                "tunnel cross section", cross_section_m2,
                f"a cross section within the train's tunnel resistance table "
                f"[{sections[0]:g}, {sections[-1]:g}] m^2", self.name)
        return float(np.interp(cross_section_m2, sections, coefficients))
