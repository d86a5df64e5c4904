"""Scalar look-up tables of the train model for step loops (compiled with mypyc,
metro_ato/_compiled.py).

The vectorised functions of `metro_ato.model.dynamics` are made for arrays and are slow per
scalar call, while a 10 ms control loop at 1000x real time has 10 us of CPU per step for
everything (BENCHMARKS.md, tracking). So the envelopes F_t,max(v), F_b,max(v) (Eq. 2, 4) are tabulated over speed (linear interpolation,
`speed_step_mps`), and the line resistance R_c (Eq. 7-8) is stored per unit mass as a
piecewise-constant function of position with exact breakpoints at gradient and tunnel
boundaries, piecewise linear inside vertical curves (`Line.with_vertical_curves`). Curves
vary continuously (clothoids): on lines with curves the pieces are additionally cut every
`curve_step_m` and take the value at their midpoint.
"""
from __future__ import annotations

import bisect
import math

from mypy_extensions import mypyc_attr
import numpy as np

from metro_ato.errors import require
from metro_ato.model.dynamics import gradient_force_n, line_resistance_n
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class TrainTables:
    """Fast scalar forces of `vehicle` on `line` [N]; `mass_scale` and `resistance_scale`
    give a train that differs from the nominal one (model mismatch of the plant)."""

    def __init__(self, vehicle: Vehicle, line: Line, speed_step_mps: float = 0.01,
                 curve_step_m: float = 1.0, mass_scale: float = 1.0,
                 resistance_scale: float = 1.0) -> None:
        require(math.isfinite(speed_step_mps) and speed_step_mps > 0, "speed_step_mps",
                speed_step_mps, "a step > 0 m/s", "TrainTables")
        self.vehicle, self.line = vehicle, line
        self.mass_kg = vehicle.mass_kg * mass_scale
        self.inv_step = 1.0 / speed_step_mps
        speeds = np.arange(0.0, vehicle.max_speed_mps + 2 * speed_step_mps, speed_step_mps)
        self._trac = vehicle.traction.force_n(speeds).tolist()
        self._brake = vehicle.braking.force_n(speeds).tolist()
        self._last = len(speeds) - 2
        d = vehicle.davis
        self.r0_n = d.r0_n * resistance_scale
        self.r1_n_per_mps = d.r1_n_per_mps * resistance_scale
        self.r2_n_per_mps2 = d.r2_n_per_mps2 * resistance_scale
        cuts = set(line.gradient_breaks_m)
        for t in line.tunnels:
            cuts.update((t.start_m, t.start_m + t.length_m))
        if line.curves:
            cuts.update(np.arange(0.0, line.length_m, curve_step_m).tolist())
            for c in line.curves:
                cuts.update((c.start_m, c.end_m))
        starts = np.array(sorted(x for x in cuts if 0.0 <= x < line.length_m))
        ends = np.append(starts[1:], line.length_m)
        probe = 0.5 * (starts + ends) if line.curves else starts
        static = line_resistance_n(vehicle, line, probe, np.zeros_like(probe))
        quad = line_resistance_n(vehicle, line, probe, np.ones_like(probe)) - static
        # Inside a vertical curve the gradient force is linear in s: its chord over the piece.
        curved = line.gradient_slope_permille_per_m_at(probe) != 0.0
        slope = np.where(curved, (gradient_force_n(vehicle, line, ends)
                                  - gradient_force_n(vehicle, line, starts))
                         / (ends - starts), 0.0)
        static = static - slope * (probe - starts)   # the value at the piece's start
        self._starts = starts.tolist()
        # Gradient and curve resistance scale with the (true) mass; tunnel drag does not.
        self._static_per_kg = (static / vehicle.mass_kg).tolist()
        self._slope_per_kg = (slope / vehicle.mass_kg).tolist()   # [N/(kg m)]
        self._quad = (quad * resistance_scale).tolist()
        self.a_max = vehicle.max_acceleration_mps2
        self.d_max = vehicle.max_deceleration_mps2
        self.effective_mass_kg = self.mass_kg * (1.0 + vehicle.rotary_mass_factor)

    @property
    def has_net_limits(self) -> bool:
        """True when the envelopes depend on position (net acceleration limits)."""
        return self.a_max is not None or self.d_max is not None

    def speed_tables(self) -> tuple[list[float], list[float], float, int]:
        """(traction table, braking table, 1/step, last index) for `speed_table_value`."""
        return self._trac, self._brake, self.inv_step, self._last

    def line_tables(self) -> tuple[list[float], list[float], list[float]]:
        """(piece starts, static resistance per kg at each start, v^2 coefficient):
        piecewise by position (the static part also grows by `line_slopes` inside a piece)."""
        return self._starts, self._static_per_kg, self._quad

    def line_slopes(self) -> list[float]:
        """d(static resistance per kg)/ds of each piece [N/(kg m)]: 0 but in vertical
        curves."""
        return self._slope_per_kg

    def line_jumps(self) -> tuple[list[float], list[float], list[float]]:
        """Where the line resistance steps (a gradient section, curve or tunnel ends), the
        start of every piece after the first: (positions, jump of the static resistance per
        kg, jump of the v^2 coefficient), each piece's start less the previous piece's end
        (0 where the change is continuous, as at the ends of a vertical curve)."""
        s, static, slope, quad = self._starts, self._static_per_kg, self._slope_per_kg, self._quad
        return (s[1:],
                [static[k] - static[k - 1] - slope[k - 1] * (s[k] - s[k - 1])
                 for k in range(1, len(s))],
                [quad[k] - quad[k - 1] for k in range(1, len(s))])

    def _interp(self, table: list[float], v: float) -> float:
        return speed_table_value(table, self.inv_step, self._last, v)

    def resistance_n(self, s: float, v: float) -> float:
        """R_b(v) + R_c(s, v) (Eq. 6-8) of this (possibly mismatched) train."""
        k = bisect.bisect_right(self._starts, s) - 1
        if k < 0:
            k = 0
        static = self._static_per_kg[k] + self._slope_per_kg[k] * (s - self._starts[k])
        return (self.r0_n + self.r1_n_per_mps * v + self.r2_n_per_mps2 * v * v
                + self.mass_kg * static + self._quad[k] * v * v)

    def max_traction_n(self, s: float, v: float, resistance_n: float | None = None) -> float:
        """F_t,max(v) (Eq. 2), capped so the net acceleration stays <= max_acceleration_mps2."""
        force = self._interp(self._trac, v)
        if self.a_max is not None:
            r = self.resistance_n(s, v) if resistance_n is None else resistance_n
            cap = self.a_max * self.effective_mass_kg + r
            force = min(force, cap) if cap > 0.0 else 0.0
        return force

    def max_braking_n(self, s: float, v: float, resistance_n: float | None = None) -> float:
        """F_b,max(v) (Eq. 4), capped so the net deceleration stays <= max_deceleration_mps2."""
        force = self._interp(self._brake, v)
        if self.d_max is not None:
            r = self.resistance_n(s, v) if resistance_n is None else resistance_n
            cap = self.d_max * self.effective_mass_kg - r
            force = min(force, cap) if cap > 0.0 else 0.0
        return force


def speed_table_value(table: list[float], inv_step: float, last: int, v_mps: float) -> float:
    """Linear interpolation in a table over speed (step 1/inv_step, `last` the last interval's
    index); negative speeds read the first value, speeds past the end the last one."""
    x = (v_mps if v_mps > 0.0 else 0.0) * inv_step
    i = int(x)
    if i >= last:
        i = last
    f = x - i
    if f > 1.0:
        f = 1.0
    return table[i] + f * (table[i + 1] - table[i])
