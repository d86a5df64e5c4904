"""The train as the controllers see it (paper Sec. 5.1, Eq. 27-31).

    dx/dt = v,    m(1+gamma) dv/dt = F_u - R_b(v) - R_c(x)                      (Eq. 27)
    da_c/dt = -(1/tau) a_c + (1/tau) a_t(t - T_d)                                (Eq. 28)
    F_u = m_n(1+gamma_n) a_c, saturated by F_t,max(v) and F_b,max(v)              (Eq. 29)
    dv/dt = a_c + d(t),  d = -(R_b + R_c)/(m(1+gamma))  (+ a random gust)        (Eq. 30-31)

The drive turns the commanded acceleration a_t into a force with the *nominal* effective mass
m_n(1+gamma_n); the train that moves has the true mass, rotary mass and resistance, so a model
mismatch shows up as a disturbance. Composition, no subclassing: tables of the model
(`TrainTables`), a `DelayLine`, an exact ZOH lag and a constant-acceleration step (as
`metro_ato.sim.simulate_phases`). The train never rolls backwards: at standstill a braking
command, or a traction force below the resistance, holds it in place. A holding brake
(`reset(hold_s=...)`) keeps a standing train in place for a while whatever the drive does:
the ATO builds up the traction effort before the departure and the brake releases on time.

The ATP (`metro_ato.plant.atp`, on unless `PlantParams.atp` is False) supervises the true speed
against the EBI curve and applies the emergency brake, held to standstill; each intervention
is recorded in `atp_events`.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import NamedTuple

from mypy_extensions import mypyc_attr
import numpy as np

from metro_ato.errors import ParameterError, require
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.plant.actuator import DelayLine, lag_factor
from metro_ato.plant.atp import AtpEvent, AtpTables
from metro_ato.model.tables import TrainTables
from metro_ato.safety.limits import SafetyLimits, section_limits

_NOISE_BLOCK = 4096


class TrainState(NamedTuple):
    """State after a plant step: true values, the forces applied over the step, and what the
    sensors report (`*_measured_*`, noisy when the plant has measurement noise)."""

    t_s: float
    s_m: float
    v_mps: float
    a_mps2: float           # true acceleration over the last step
    traction_n: float
    braking_n: float
    actuator_mps2: float    # a_c, the lagged, delayed command (before saturation)
    s_measured_m: float
    v_measured_mps: float


@mypyc_attr(native_class=False)  # a plain Python class: pickles, copies
@dataclass(frozen=True)
class PlantParams:
    """Actuator, mismatch and noise of the plant. Percentages are true-minus-nominal."""

    delay_s: float = 0.5                  # T_d (Eq. 28)
    lag_s: float = 0.1                    # tau (Eq. 28); 0: no lag
    dt_s: float = 0.01                    # fixed step = control step
    mass_error_pct: float = 0.0
    rotary_mass_error_pct: float = 0.0
    resistance_error_pct: float = 0.0     # Davis resistance and tunnel drag
    speed_noise_std_mps: float = 0.0
    position_noise_std_m: float = 0.0
    disturbance_std_mps2: float = 0.0     # random gust: Ornstein-Uhlenbeck acceleration
    disturbance_correlation_s: float = 5.0
    speed_table_step_mps: float = 0.01
    atp: bool = True                      # supervise the EBI curve, emergency brake
    atp_margin_mps: float = 0.02          # trigger this much earlier than needed

    def __post_init__(self) -> None:
        owner = "PlantParams"
        for name, low, strict, high in (
                ("delay_s", 0.0, False, 10.0), ("lag_s", 0.0, False, 10.0),
                ("dt_s", 1e-4, False, 1.0),  # below 0.1 ms a trip is millions of steps
                ("mass_error_pct", -50.0, False, 100.0),
                ("rotary_mass_error_pct", -100.0, False, 400.0),
                ("resistance_error_pct", -100.0, False, 400.0),
                ("speed_noise_std_mps", 0.0, False, math.inf),
                ("position_noise_std_m", 0.0, False, math.inf),
                ("disturbance_std_mps2", 0.0, False, math.inf),
                ("disturbance_correlation_s", 0.0, True, math.inf),
                ("speed_table_step_mps", 0.0, True, math.inf),
                ("atp_margin_mps", 0.0, False, 5.0)):
            _check_finite(owner, name, getattr(self, name), low, strict, high)
        require(isinstance(self.atp, bool), "atp", self.atp, "True or False", owner)

    @property
    def needs_rng(self) -> bool:
        return (self.speed_noise_std_mps > 0 or self.position_noise_std_m > 0
                or self.disturbance_std_mps2 > 0)


def _check_finite(owner: str, name: str, value: object, low: float, strict: bool,
                  high: float) -> None:
    """A finite number > low (>= low unless strict) and <= high, or a ParameterError."""
    ok = (isinstance(value, (int, float)) and math.isfinite(value)
          and (value > low if strict else value >= low) and value <= high)
    bound = f"{'>' if strict else '>='} {low:g}" + (
        f" and <= {high:g}" if math.isfinite(high) else "")
    require(ok, name, value, f"a finite number {bound}", owner)


@mypyc_attr(serializable=True, allow_interpreted_subclasses=True)
class TrainPlant:
    """Fixed-step, deterministic plant: `reset()` then `step(a_cmd_mps2) -> TrainState`."""

    def __init__(self, vehicle: Vehicle, line: Line, params: PlantParams = PlantParams(),
                 rng: np.random.Generator | None = None,
                 limits: SafetyLimits | None = None) -> None:
        """`limits`: the safety limits of `vehicle` on `line` (computed when None and the ATP
        is on; pass them to build many plants cheaply)."""
        if params.needs_rng and rng is None:
            raise ParameterError("rng", None, "a numpy Generator when the plant has noise or a "
                                 "random disturbance", "TrainPlant")
        self.vehicle, self.line, self.params = vehicle, line, params
        self.true = TrainTables(vehicle, line, params.speed_table_step_mps,
                                mass_scale=1.0 + params.mass_error_pct / 100.0,
                                resistance_scale=1.0 + params.resistance_error_pct / 100.0)
        self.nominal_tables = TrainTables(vehicle, line, params.speed_table_step_mps)
        gamma = vehicle.rotary_mass_factor * (1.0 + params.rotary_mass_error_pct / 100.0)
        self._m_true = self.true.mass_kg * (1.0 + gamma)
        self._m_nominal = vehicle.effective_mass_kg
        self._delay = DelayLine(params.delay_s, params.dt_s)
        self._alpha = lag_factor(params.lag_s, params.dt_s)
        self._ou = math.exp(-params.dt_s / params.disturbance_correlation_s)
        self._ou_gain = params.disturbance_std_mps2 * math.sqrt(1.0 - self._ou ** 2)
        self._rng = rng
        # Flattened tables and constants for the step loop.
        self._starts, static_per_kg, self._quad = self.true.line_tables()
        self._static_n = [x * self.true.mass_kg for x in static_per_kg]
        self._slope_n = [x * self.true.mass_kg for x in self.true.line_slopes()]
        self._r0, self._r1, self._r2 = (self.true.r0_n, self.true.r1_n_per_mps,
                                        self.true.r2_n_per_mps2)
        self._inv_m_true = 1.0 / self._m_true
        self._dt = params.dt_s
        self._lag = params.lag_s
        self._gusty = params.disturbance_std_mps2 > 0.0
        self._noisy = params.speed_noise_std_mps > 0.0 or params.position_noise_std_m > 0.0
        self.atp_tables: AtpTables | None = None
        self.limits = limits  # what the ATP supervises (and the ATO's guard reads)
        if params.atp:
            if limits is None:
                limits = self.limits = section_limits(vehicle, line)
            starts, static, slope = self._starts, self._static_n, self._slope_n

            def static_n(x: float) -> float:
                k = bisect_right(starts, x) - 1
                k = k if k > 0 else 0
                return static[k] + slope[k] * (x - starts[k])

            self.atp_tables = AtpTables(vehicle, line, limits.ebi, static_n, self._m_true,
                                        params.lag_s, params.dt_s, params.atp_margin_mps)
        self.reset()

    def reset(self, s0_m: float = 0.0, v0_mps: float = 0.0,
              rng: np.random.Generator | None = None, hold_s: float = 0.0) -> TrainState:
        """Back to standstill (or (s0, v0)) at t = 0 with an empty actuator; a new `rng`
        replaces the old one (same seed, same run). A train at rest is held by its holding
        brake for the first `hold_s` (rounded to steps), whatever the drive does."""
        require(math.isfinite(s0_m) and math.isfinite(v0_mps) and v0_mps >= 0.0, "v0_mps",
                v0_mps, "a finite speed >= 0", "TrainPlant.reset")
        require(math.isfinite(hold_s) and hold_s >= 0.0, "hold_s", hold_s,
                "a holding time >= 0 s", "TrainPlant.reset")
        self._hold = int(round(hold_s / self._dt)) if v0_mps == 0.0 else 0
        self.atp_events: list[AtpEvent] = []
        self._emergency = False
        self._eb_steps = 0
        if rng is not None:
            self._rng = rng
        self._t, self._s, self._v, self._a = 0.0, float(s0_m), float(v0_mps), 0.0
        self._steps = 0
        self._ac = 0.0
        self._gust = 0.0
        self._delay.reset(0.0)
        self._noise: list[float] = []
        self._k = 0
        self.state = TrainState(0.0, self._s, self._v, 0.0, 0.0, 0.0, 0.0, self._s, self._v)
        return self.state

    def _normal(self) -> float:
        if self._k >= len(self._noise):
            rng = self._rng
            assert rng is not None  # the constructor requires it when the plant is noisy
            self._noise = rng.standard_normal(_NOISE_BLOCK).tolist()
            self._k = 0
        x = self._noise[self._k]
        self._k += 1
        return x

    @property
    def emergency_braking(self) -> bool:
        """True while the ATP's emergency brake is applied."""
        return self._emergency

    def step(self, a_cmd_mps2: float) -> TrainState:
        """Apply the commanded acceleration a_t for one step; a non-finite command brakes
        at full force (fail safe). Written out in plain floats: it runs every 10 ms."""
        u = a_cmd_mps2
        if not (u == u and -1e9 < u < 1e9):
            u = -1e9
        delayed = self._delay.push(u)  # transport delay T_d, then the lag tau
        ac = self._ac + self._alpha * (delayed - self._ac)
        self._ac = ac
        s, v = self._s, self._v
        # R_b + R_c of the true train (TrainTables.resistance_n, in Horner form).
        k = bisect_right(self._starts, s) - 1
        if k < 0:
            k = 0
        resistance = (self._r0 + (self._r1 + (self._r2 + self._quad[k]) * v) * v
                      + (self._static_n[k] + self._slope_n[k] * (s - self._starts[k])))
        if self._emergency:
            traction, braking = self._emergency_forces(v)
        else:
            force = ac * self._m_nominal
            if force >= 0.0:
                cap = self.true.max_traction_n(s, v, resistance)
                traction = force if force < cap else cap
                braking = 0.0
            else:
                cap = self.true.max_braking_n(s, v, resistance)
                traction = 0.0
                braking = -force if -force < cap else cap
        a = (traction - braking - resistance) * self._inv_m_true
        if self._gusty:
            self._gust = self._ou * self._gust + self._ou_gain * self._normal()
            a += self._gust
        steps = self._steps
        if v <= 0.0 and (a < 0.0 or steps < self._hold):
            a, v = 0.0, 0.0  # held at standstill: nothing pulls it backwards
        dt = self._dt
        v_end = v + a * dt
        if v_end < 0.0:  # stops inside the step: cut at the standstill
            stop = -v / a
            s += v * stop + 0.5 * a * stop * stop
            v_end = 0.0
        else:
            s += (v + 0.5 * a * dt) * dt
        steps += 1
        self._steps = steps
        t = self._t = steps * dt  # no drift from summing dt
        self._s, self._v, self._a = s, v_end, a
        atp = self.atp_tables
        if atp is not None:
            if self._emergency:
                if v_end <= 0.0:  # held to standstill: released, the ATO may drive on
                    self._emergency = False
            else:
                c = int(s * atp.inv_step) if s > 0.0 else 0
                if c > atp.last:
                    c = atp.last
                inv_m = self._inv_m_true
                held = braking * inv_m
                pull = -atp.pull_min[c] - held  # a_c at worst: line pull less held brake
                traction_gain = traction * inv_m * self._lag
                gain = traction_gain + (pull * atp.reaction_s if pull > 0.0 else 0.0)
                if v_end + gain >= atp.trigger_mps[c]:  # near the curve: walk the reaction
                    supervised = atp.reaction_crossing(c, s, v_end, traction_gain, held)
                    if supervised >= 0.0:
                        self._trigger(c, v_end, gain, supervised, traction, braking)
        s_meas, v_meas = s, v_end
        if self._noisy:
            p = self.params
            if p.position_noise_std_m > 0.0:
                s_meas += p.position_noise_std_m * self._normal()
            if p.speed_noise_std_mps > 0.0:
                v_meas += p.speed_noise_std_mps * self._normal()
        self.state = state = _new_tuple(TrainState, (t, s, v_end, a, traction, braking,
                                                      ac, s_meas, v_meas))
        return state

    def _trigger(self, cell: int, v: float, gain: float, supervised: float, traction: float,
                 braking: float) -> None:
        """The ATP applies the emergency brake from the next step on (module atp)."""
        atp = self.atp_tables
        assert atp is not None  # only the ATP triggers
        self._emergency = True
        self._eb_steps = 0
        self._eb_traction, self._eb_service = traction, braking
        self.atp_events.append(AtpEvent(self._steps, self._t, self._s, v, atp.ebi[cell],
                                        supervised, v + gain))

    def _emergency_forces(self, v: float) -> tuple[float, float]:
        """(traction, braking) [N] under the emergency brake: the traction decays with the
        actuator lag; the service brake in force is held while the emergency brake builds
        up, then the emergency brake acts, m_true (1 + gamma_true) a_e(v)."""
        atp = self.atp_tables
        assert atp is not None  # only the ATP applies the emergency brake
        self._eb_steps += 1
        self._eb_traction *= 1.0 - self._alpha
        if self._eb_steps * self._dt <= atp.build_up_s:
            return self._eb_traction, self._eb_service
        eb = self._m_true * atp.eb_deceleration(v)
        return self._eb_traction, max(eb, self._eb_service)


_new_tuple = tuple.__new__  # TrainState(...) without the slow Python-level constructor
