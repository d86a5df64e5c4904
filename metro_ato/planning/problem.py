"""The planning problem: one interval, one trip time, one speed limit (paper Sec. 3-4).

The train model is discretised over distance on a uniform grid s_0 = 0 < ... < s_n = L. In
cell k the acceleration a_k is constant, so E = v^2 / 2 changes linearly,
E_{k+1} = E_k + a_k ds, and the cell takes 2 ds / (v_k + v_{k+1}) (exact for constant a). In
each cell one constant control factor of the traction or braking envelope applies (Eq. 3, 5),
so the envelopes are read over the cell: the tables give, at the cell-start speed, the mean
of the envelope (net of the train's resistance R_b(v)) from that speed to the speed full
traction or full braking reaches at the cell's end (`_over_cell`). The line's resistance
R_c(s) (gradient, curves, tunnels; Eq. 7-8) is its mean over the cell, so a cell's energy
balance is exact for the gradient wherever a gradient changes inside the cell (the work of
the gradient force over a cell is m g times the height gained). The envelope constraints
read the resistance at the cell start; the traction a plan states is the force that carries
the train over the cell, F_k = m(1+gamma) a_k + the resistance averaged over the cell (the
trapezoid of its two ends, exact for the v^2 terms: `Track.resistance_over`) when positive,
braking otherwise, and the traction work is E = sum F_k ds (Eq. 11-13). Every planner
(heuristic and exact) plans on this same grid, with the same envelopes and the same speed
limit.

`Track` holds what every evaluation needs, tabulated once: the speed cap at each grid point
(the smaller limit of the two adjacent cells, so a cell whose speed is monotone between its
ends never crosses the limit inside), the braking curves towards every limit drop and the stop,
and the acceleration tables of the traction, braking and resistance forces.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from metro_ato.errors import InfeasibleError, require
from metro_ato.model.dynamics import cell_line_resistance_work
from metro_ato.model.energy import OBJECTIVES, ElectricalEnergy
from metro_ato.model.line import Line
from metro_ato.model.tables import TrainTables
from metro_ato.model.vehicle import Vehicle
from metro_ato.planning.bridging import bridge_plateaus
from metro_ato.safety.limits import SafetyLimits, SpeedCurve, section_limits

SPEED_LIMIT_KINDS = ("safety", "line")
TABLE_STEP_MPS = 0.01
OVER_CELL_SAMPLES = 6     # midpoints of a cell's mean of the envelope (`_over_cell`)
OVER_CELL_ITERATIONS = 3  # fixed-point steps to a cell's end speed (`_over_cell`)


@dataclass(frozen=True)
class Penalties:
    """Punctuality and comfort penalties of the fitness (Eq. 14-18), in units of `energy_scale`.

    R_t = E_ref (exp(rho_t (T_error / T_E)^2) - 1): smooth, about 6.9 % of E_ref at 1 s and
    10 E_ref at T_E = 6 s, so no energy saving (at most E_ref) can pay for an error of T_E.
    R_com = E_ref (exp(rho_c x^2) - 1) with x = max(0, J_peak - f J_d) / ((1 - f) J_d): zero
    below f J_d and 10 E_ref at J_d, so the peak jerk J_peak stays below J_d.
    The same shape bounds the average jerk J_avg by `max_average_jerk_mps3` (infinite: no
    such term, the paper's fitness): J_avg is the total variation of the cells' accelerations
    over the trip time (metrics.average_jerk_mps3 of the profile, with T_D for T_R), and the
    free fraction f of the bound is the margin left for the controller tracking the plan.
    """

    max_time_error_s: float = 6.0          # T_E
    max_jerk_mps3: float = 1.0             # J_d (Table 2)
    punctuality_rho: float = math.log(11.0)
    comfort_rho: float = math.log(11.0)
    comfort_free_fraction: float = 0.9     # f: no comfort penalty below f J_d
    max_average_jerk_mps3: float = math.inf   # bound on J_avg (Eq. 16); inf: none

    def __post_init__(self) -> None:
        owner = "Penalties"
        for name in ("max_time_error_s", "max_jerk_mps3", "punctuality_rho", "comfort_rho"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, name, value, "a number > 0", owner)
        require(not math.isnan(self.max_average_jerk_mps3) and self.max_average_jerk_mps3 > 0,
                "max_average_jerk_mps3", self.max_average_jerk_mps3,
                "a bound > 0 m/s^3 (inf: none)", owner)
        require(0.0 <= self.comfort_free_fraction < 1.0, "comfort_free_fraction",
                self.comfort_free_fraction, "a fraction in [0, 1)", owner)


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """Run `line` (one interval, stop to stop) with `vehicle` in `trip_time_s` (T_D)."""

    vehicle: Vehicle
    line: Line
    trip_time_s: float
    speed_limit: str = "safety"        # "safety": Sec. 4.1 safety limit; "line": fixed limits
    step_m: float = 10.0               # ds of the distance grid
    start_speed_mps: float = 0.0
    end_speed_mps: float = 0.0
    penalties: Penalties = field(default_factory=Penalties)
    braking_margin: float = 1.0        # heuristic braking curves use this share of F_b,max
    # Tracking headroom (all methods): plan with these shares of the traction and braking
    # envelopes (and of the train's net acceleration and deceleration limits, where it has
    # them) and this far under the speed limit, so a controller tracking the profile against
    # a delayed train has force and speed to spare. 1, 1, 0 = the paper's setting.
    traction_share: float = 1.0
    braking_share: float = 1.0
    speed_margin_mps: float = 0.0
    # Comfort headroom (all methods): plan at most this net acceleration and deceleration
    # [m/s^2] (None: the train's own limits, if it has any); planning.headroom derives them
    # from the tracking target on the average jerk (Eq. 16-17).
    max_acceleration_mps2: float | None = None
    max_deceleration_mps2: float | None = None
    # Comfort braking (the heuristics' decoder): bridge the service curve's short plateaus
    # with one constant deceleration where it is at least this share of the steepest one it
    # replaces (planning.bridging; None: the curve as it is); planning.headroom.
    # plan_for_tracking plans comfort plans with it too.
    bridge_ratio: float | None = None
    # What the planners minimise: "traction", the traction work at the wheel (Eq. 11-13), or
    # "net", the net electrical energy at the current collector (model/energy.py).
    objective: str = "traction"

    def __post_init__(self) -> None:
        owner = "PlanningProblem"
        require(self.objective in OBJECTIVES, "objective", self.objective,
                " or ".join(OBJECTIVES), owner)
        require(self.speed_limit in SPEED_LIMIT_KINDS, "speed_limit", self.speed_limit,
                " or ".join(SPEED_LIMIT_KINDS), owner)
        require(math.isfinite(self.step_m) and 0.5 <= self.step_m <= 50.0, "step_m",
                self.step_m, "a grid step in [0.5, 50] m", owner)
        require(math.isfinite(self.trip_time_s) and self.trip_time_s > 0, "trip_time_s",
                self.trip_time_s, "a trip time > 0 s", owner)
        require(math.isfinite(self.start_speed_mps)
                and 0.0 <= self.start_speed_mps <= self.vehicle.max_speed_mps,
                "start_speed_mps", self.start_speed_mps,
                f"a speed in [0, {self.vehicle.max_speed_mps:g}] m/s (the train's top speed; "
                "Track checks it against the limit at the start)", owner)
        require(math.isfinite(self.end_speed_mps) and 0.0 <= self.end_speed_mps <= 2.0,
                "end_speed_mps", self.end_speed_mps, "a crawling speed in [0, 2] m/s", owner)
        for name in ("traction_share", "braking_share"):
            value = getattr(self, name)
            require(math.isfinite(value) and 0.5 <= value <= 1.0, name, value,
                    "a share of the envelope in [0.5, 1]", owner)
        require(math.isfinite(self.speed_margin_mps) and 0.0 <= self.speed_margin_mps <= 5.0,
                "speed_margin_mps", self.speed_margin_mps, "a margin in [0, 5] m/s", owner)
        require(0.5 <= self.braking_margin <= 1.0, "braking_margin", self.braking_margin,
                "a share in [0.5, 1]", owner)
        require(self.bridge_ratio is None or (math.isfinite(self.bridge_ratio)
                                              and 0.0 < self.bridge_ratio <= 1.0),
                "bridge_ratio", self.bridge_ratio, "None or a share in (0, 1]", owner)
        for name in ("max_acceleration_mps2", "max_deceleration_mps2"):
            value = getattr(self, name)
            require(value is None or (math.isfinite(value) and value > 0.0), name, value,
                    "None or a limit > 0 m/s^2", owner)

    @cached_property
    def track(self) -> "Track":
        return Track(self)

    def with_trip_time(self, trip_time_s: float) -> "PlanningProblem":
        """This problem for another T_D, sharing its Track (which does not depend on T_D)."""
        other = replace(self, trip_time_s=trip_time_s)
        other.__dict__["track"] = self.track   # where cached_property keeps its value
        return other

    def under_limits(self, limits: SafetyLimits) -> "PlanningProblem":
        """This problem with its Track built under `limits`, the safety limits of its line
        (for example a longer line's, `SafetyLimits.part`), instead of computing them; a
        problem `replace`d from it computes its own again."""
        other = replace(self)
        other.__dict__["track"] = Track(other, limits)
        return other

    def check_trip_time(self) -> None:
        """Raise InfeasibleError when T_D is below the minimum running time on the grid."""
        minimum = self.track.minimum_running_time_s
        if self.trip_time_s < minimum:
            raise InfeasibleError(
                f"trip time {self.trip_time_s:g} s is below the minimum running time "
                f"{minimum:.2f} s of {self.vehicle.name} on {self.line.name} under the "
                f"{self.speed_limit} speed limit: choose a trip time >= {minimum:.2f} s")


def _shared(train_limit: float | None, share: float) -> float | None:
    """`share` of an optional net limit of the train (None: no limit)."""
    return None if train_limit is None else share * train_limit


def _tighter(train_limit: float | None, plan_limit: float | None) -> float | None:
    """The smaller of two optional limits (None: no limit)."""
    if train_limit is None:
        return plan_limit
    return train_limit if plan_limit is None else min(train_limit, plan_limit)


def _over_cell(speeds: np.ndarray, accel, ds_m: float, pull: float,
               braking: bool = False) -> np.ndarray:
    """The envelope `accel(v)` (net acceleration, or deceleration with `braking`, on level
    track, N/kg) tabulated over `speeds` and read over a cell: its mean along E = v^2/2 linear
    from a cell start at each table speed to the cell end that full traction or full braking
    reaches, with the steepest descent's `pull` (which raises the end speed, where the
    envelopes are lower), so a cell planned at the envelope is one a constant control factor
    drives (Eq. 2-5 held over the cell)."""
    frac = (np.arange(OVER_CELL_SAMPLES) + 0.5) / OVER_CELL_SAMPLES
    e0 = 0.5 * speeds ** 2
    mean = accel(speeds)
    for _ in range(OVER_CELL_ITERATIONS):
        step = -ds_m * (mean - pull) if braking else ds_m * (mean + pull)
        e1 = np.maximum(e0 + step, 0.0)
        v = np.sqrt(2.0 * (e0[:, None] + frac[None, :] * (e1 - e0)[:, None]))
        mean = accel(v.ravel()).reshape(v.shape).mean(axis=1)
    return mean


def _fixed_limit_curve(line: Line, step_m: float = 1.0) -> SpeedCurve:
    """The fixed line limits V_L on a 1 m grid, the smaller side where a limit changes inside
    a cell (as `compute_safety_limits` samples its `fixed` curve)."""
    grid = np.linspace(0.0, line.length_m, int(math.ceil(line.length_m / step_m)) + 1)
    limits = line.speed_limits_mps
    left = limits.minimum_over(grid, np.append(grid[1:], grid[-1]))
    right = limits.minimum_over(np.insert(grid[:-1], 0, grid[0]), grid)
    return SpeedCurve(grid, np.minimum(left, right))


class Track:
    """Grid, limits and force tables of a problem (accelerations in m/s^2 per unit mass)."""

    def __init__(self, problem: PlanningProblem, limits: SafetyLimits | None = None) -> None:
        vehicle, line = problem.vehicle, problem.line
        self.problem = problem
        if limits is not None:
            self.__dict__["limits"] = limits   # the cached_property `limits`, given
        n = max(4, int(math.ceil(line.length_m / problem.step_m)))
        self.s_m = np.linspace(0.0, line.length_m, n + 1)
        self.ds_m = float(self.s_m[1] - self.s_m[0])
        self.n_cells = n
        self.m_eff_kg = vehicle.effective_mass_kg
        self.limit_curve: SpeedCurve = (self.limits.safety if problem.speed_limit == "safety"
                                        else _fixed_limit_curve(line))
        self.cap_mps = np.maximum(
            self._cap_on_grid(self.limit_curve, vehicle.max_speed_mps) - problem.speed_margin_mps,
            0.1)
        self._check_start_speed()
        # A train already moving may start between the margin and the limit itself.
        self.cap_mps[0] = max(self.cap_mps[0], problem.start_speed_mps)
        speeds = np.arange(0.0, vehicle.max_speed_mps + 3 * TABLE_STEP_MPS, TABLE_STEP_MPS)
        davis = vehicle.davis.force_n(speeds)
        m = self.m_eff_kg
        top = np.minimum(speeds, vehicle.max_speed_mps)
        self.davis_tab = davis / m
        static, quad = self._cell_mean_line_resistance()
        self.static = static / m   # per cell (the last entry repeats the last cell)
        self.quad = quad / m
        pull = max(0.0, -float(np.min(self.static)))   # the steepest descent's pull [N/kg]
        top_v = vehicle.max_speed_mps

        def trac(v):
            return (problem.traction_share * vehicle.traction.force_n(np.minimum(v, top_v))
                    - vehicle.davis.force_n(v)) / m

        def brake(v):
            return (problem.braking_share * vehicle.braking.force_n(np.minimum(v, top_v))
                    + vehicle.davis.force_n(v)) / m
        self.trac_tab = _over_cell(speeds, trac, self.ds_m, pull)
        # braking: the lower of the means on level track and on the steepest descent (the
        # envelope falls with the speed where it is power-limited, the resistance rises)
        self.brake_tab = np.minimum(_over_cell(speeds, brake, self.ds_m, 0.0, braking=True),
                                    _over_cell(speeds, brake, self.ds_m, pull, braking=True))
        chain = vehicle.electrical
        self.net = problem.objective == "net"
        self.traction_efficiency = chain.traction_efficiency
        self.regen_credit = chain.regeneration_credit
        self.aux_power_w_per_kg = chain.auxiliary_power_w / m
        self.regen_tab = vehicle.electric_brake_force_n(top) / m   # F_e(v) / m_eff
        # The shares leave their headroom on the train's net limits too: where a limit caps
        # the envelope (a train whose brake could give 10 m/s^2, limited to 1.1), a share
        # of the envelope alone would leave the controller none.
        self.a_max = _tighter(_shared(vehicle.max_acceleration_mps2, problem.traction_share),
                              problem.max_acceleration_mps2)
        self.d_max = _tighter(_shared(vehicle.max_deceleration_mps2, problem.braking_share),
                              problem.max_deceleration_mps2)
        self.brake_curve_e = self._braking_curve(1.0)
        self.service_curve_e = self._braking_curve(problem.braking_margin)
        if problem.bridge_ratio is not None:
            bridged = bridge_plateaus(self.service_curve_e, self.ds_m, problem.bridge_ratio)
            # a train starting above the bridge keeps the curve as it is
            if bridged[0] >= 0.5 * problem.start_speed_mps ** 2:
                self.service_curve_e = bridged
        e0 = 0.5 * problem.start_speed_mps ** 2
        if e0 > self.brake_curve_e[0] * (1.0 + 1e-9) + 1e-9:
            v_max = math.sqrt(2.0 * self.brake_curve_e[0])
            raise InfeasibleError(
                f"start speed {problem.start_speed_mps:g} m/s on {line.name}: "
                f"{vehicle.name} cannot brake in time for the limit or the stop ahead; "
                f"the highest start speed that can is {v_max:.2f} m/s")

    def _check_start_speed(self) -> None:
        problem = self.problem
        at_start = float(min(self.limit_curve.at(np.array([0.0]))[0],
                             problem.vehicle.max_speed_mps))
        if problem.start_speed_mps > at_start + 1e-9:
            raise InfeasibleError(
                f"start speed {problem.start_speed_mps:g} m/s is above the {problem.speed_limit}"
                f" speed limit {at_start:.2f} m/s at the start of {problem.line.name}: "
                f"choose a start speed <= {at_start:.2f} m/s")

    def _cell_mean_line_resistance(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean over each cell of R_c(s, v) = static(s) + quad(s) v^2 [N]
        (`cell_line_resistance_work` over ds), the last entry repeating the last cell."""
        work = cell_line_resistance_work(self.problem.vehicle, self.problem.line, self.s_m)
        static, quad = (w / self.ds_m for w in work)
        return np.append(static, static[-1]), np.append(quad, quad[-1])

    @cached_property
    def resistance_jumps(self) -> tuple[np.ndarray, np.ndarray]:
        """The cell means of the part of the line resistance per unit effective mass that
        steps (`TrainTables.line_jumps`: gradient sections, curves, tunnels; not the linear
        change inside a vertical curve): (static [m/s^2], v^2 coefficient [1/m]) per cell,
        a step inside a cell shared by the cell's two ends (planning.comfort)."""
        vehicle = self.problem.vehicle
        x, static, quad = (np.asarray(v, dtype=float) for v in
                           TrainTables(vehicle, self.problem.line).line_jumps())
        lo, hi = self.s_m[:-1, np.newaxis], self.s_m[1:, np.newaxis]
        share = np.clip((hi - x[np.newaxis, :]) / (hi - lo), 0.0, 1.0)  # of each cell past x
        return (share @ static * (vehicle.mass_kg / self.m_eff_kg),
                share @ quad / self.m_eff_kg)

    @cached_property
    def limits(self) -> SafetyLimits:
        """The safety limits of Sec. 4.1 (computed when first asked for: planning under the
        line limits does not need them)."""
        return section_limits(self.problem.vehicle, self.problem.line)

    @staticmethod
    def _cap_on_grid_points(curve: SpeedCurve, grid: np.ndarray, ds: float) -> np.ndarray:
        fine = np.linspace(0.0, grid[-1], int(math.ceil(grid[-1] / min(0.5, ds / 4))) + 1)
        values = curve.at(fine)
        idx = np.clip(np.searchsorted(grid, fine, side="right") - 1, 0, len(grid) - 2)
        cell_min = np.full(len(grid) - 1, np.inf)
        np.minimum.at(cell_min, idx, values)
        cap = np.empty(len(grid))
        cap[0] = cell_min[0]
        cap[-1] = cell_min[-1]
        cap[1:-1] = np.minimum(cell_min[:-1], cell_min[1:])
        return cap

    def _cap_on_grid(self, curve: SpeedCurve, top_speed_mps: float) -> np.ndarray:
        return np.minimum(self._cap_on_grid_points(curve, self.s_m, self.ds_m), top_speed_mps)

    def _lookup(self, table: np.ndarray, v: np.ndarray) -> np.ndarray:
        x = v * (1.0 / TABLE_STEP_MPS)
        i = np.minimum(x.astype(np.int64), len(table) - 2)
        # table[i] + (x - i) (table[i + 1] - table[i]), with in-place steps: on a population's
        # paths each temporary is large and costs its allocation
        x -= i
        step = table[i + 1]
        at = table[i]
        step -= at
        step *= x
        at += step
        return at

    def resistance(self, k, v: np.ndarray) -> np.ndarray:
        """R(s_k, v) / m_eff."""
        r = self._lookup(self.davis_tab, v) + self.static[k]
        quad_v2 = self.quad[k] * v
        quad_v2 *= v   # in place, as in `_lookup`
        r += quad_v2
        return r

    def resistance_over(self, k, v0: np.ndarray, v1: np.ndarray) -> np.ndarray:
        """R / m_eff averaged over cell k run from v0 to v1 at constant acceleration: the
        trapezoid of `resistance` at both ends (exact for the v^2 terms, E being linear in s).
        What a plan states its traction with (`cell_force`)."""
        return 0.5 * (self.resistance(k, v0) + self.resistance(k, v1))

    def cell_force(self, e: np.ndarray) -> np.ndarray:
        """Net force per unit mass [N/kg] of every cell of paths E (..., n+1):
        (E_k+1 - E_k) / ds + `resistance_over` the cell; its positive part times ds is the
        cell's traction work (Eq. 11-13), the mean force a constant control factor applies."""
        v = np.maximum(e, 0.0)   # sqrt(2 max(E, 0)), in place as in `_lookup`
        v *= 2.0
        np.sqrt(v, out=v)
        cells = np.arange(np.shape(e)[-1] - 1)
        force = np.diff(e, axis=-1) / self.ds_m
        force += self.resistance_over(cells, v[..., :-1], v[..., 1:])
        return force

    def regen_force(self, v: np.ndarray) -> np.ndarray:
        """F_e(v) / m_eff: the electric brake's envelope (zero below its fade-out speed)."""
        return self._lookup(self.regen_tab, v)

    def cell_cost(self, v: np.ndarray, force: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """The objective of cells per unit effective mass [J/kg] from their start speed v,
        net force `force` = a + R [N/kg] and time dt: the traction work max(force, 0) ds, or
        with the objective "net" the net electrical energy of model/energy.py,
        (max(force, 0) / eta_t - r eta_b min(max(-force, 0), F_e(v) / m)) ds + P_aux dt / m."""
        ds = self.ds_m
        if not self.net:
            return np.maximum(force, 0.0) * ds
        regen = np.minimum(np.maximum(-force, 0.0), self.regen_force(v))
        return ((np.maximum(force, 0.0) / self.traction_efficiency - self.regen_credit * regen)
                * ds + self.aux_power_w_per_kg * dt)

    def electrical_energy(self, e: np.ndarray) -> ElectricalEnergy:
        """Drawn, regenerated and auxiliary energy of the path E (n+1,) on the grid, with the
        forces held over each cell and F_e read from the planner's table (so that
        `cell_cost` sums to drawn - regenerated + auxiliary)."""
        ds = self.ds_m
        v = np.sqrt(2.0 * np.maximum(e, 0.0))
        force = self.cell_force(e)
        dt = 2.0 * ds / np.maximum(v[:-1] + v[1:], 1e-9)
        regen = np.minimum(np.maximum(-force, 0.0), self.regen_force(v[:-1]))
        m = self.m_eff_kg
        return ElectricalEnergy(
            drawn_j=float(np.sum(np.maximum(force, 0.0))) * ds * m / self.traction_efficiency,
            regenerated_j=self.regen_credit * float(np.sum(regen)) * ds * m,
            auxiliary_j=self.aux_power_w_per_kg * m * float(np.sum(dt)))

    def envelopes(self, k, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(`resistance`, `traction_accel`, `braking_decel`) in cell k at once, capped, with
        one table index for the three (the same values as the three calls)."""
        x = v * (1.0 / TABLE_STEP_MPS)
        i = np.minimum(x.astype(np.int64), len(self.davis_tab) - 2)
        f = x - i
        static, quad_v2 = self.static[k], self.quad[k] * v * v
        davis, trac, brake = (t[i] + f * (t[i + 1] - t[i])
                              for t in (self.davis_tab, self.trac_tab, self.brake_tab))
        resist = davis + static + quad_v2
        a = trac - static - quad_v2
        if self.a_max is not None:
            a = np.minimum(a, self.a_max)
        d = brake + static + quad_v2
        if self.d_max is not None:
            d = np.maximum(np.minimum(d, self.d_max), resist)
        return resist, a, d

    def traction_accel(self, k, v: np.ndarray, capped: bool = True) -> np.ndarray:
        """Net acceleration under full traction in cell k (`capped`: at most the vehicle's
        max acceleration)."""
        a = self._lookup(self.trac_tab, v) - self.static[k] - self.quad[k] * v * v
        return a if (self.a_max is None or not capped) else np.minimum(a, self.a_max)

    def braking_decel(self, k, v: np.ndarray, capped: bool = True) -> np.ndarray:
        """Net deceleration (> 0) under full braking in cell k (`capped`: at most the
        vehicle's max deceleration, but never below coasting's)."""
        d = self._lookup(self.brake_tab, v) + self.static[k] + self.quad[k] * v * v
        if self.d_max is None or not capped:
            return d
        return np.maximum(np.minimum(d, self.d_max), self.resistance(k, v))

    def _scalar(self, table: np.ndarray):
        """The look-up of `_lookup` for one float speed, on Python floats (the recursions
        below are sequential, where numpy's per-call cost would dominate)."""
        tab = table.tolist()
        last = len(tab) - 2
        inv = 1.0 / TABLE_STEP_MPS

        def at(v: float) -> float:
            x = v * inv
            i = min(int(x), last)
            return tab[i] + (x - i) * (tab[i + 1] - tab[i])
        return at

    def _braking_curve(self, share: float) -> np.ndarray:
        """Highest E_k from which braking with `share` of F_b,max (forces held at the cell
        start) keeps v under the cap and reaches the end speed at the stop."""
        cap_e = (0.5 * self.cap_mps ** 2).tolist()
        brake, davis = self._scalar(self.brake_tab), self._scalar(self.davis_tab)
        static, quad = self.static.tolist(), self.quad.tolist()
        d_max = math.inf if self.d_max is None else self.d_max
        e = [0.0] * (self.n_cells + 1)
        e[-1] = 0.5 * self.problem.end_speed_mps ** 2
        ds = self.ds_m
        for k in range(self.n_cells - 1, -1, -1):
            guess = e[k + 1]
            for _ in range(4):  # E_k - ds d(v_k) = E_{k+1}, solved by fixed point
                v = math.sqrt(2.0 * guess)
                line = static[k] + quad[k] * v * v
                resist = davis(v) + line
                full = max(min(brake(v) + line, d_max), resist)
                guess = e[k + 1] + ds * (resist + share * (full - resist))
            e[k] = min(cap_e[k], guess)
        return np.array(e)

    @cached_property
    def ceiling_e(self) -> np.ndarray:
        """Fastest profile on the grid: full traction, capped by the full-braking curve."""
        trac = self._scalar(self.trac_tab)
        static, quad = self.static.tolist(), self.quad.tolist()
        a_max = math.inf if self.a_max is None else self.a_max
        top = self.brake_curve_e.tolist()
        e = [0.0] * (self.n_cells + 1)
        e[0] = 0.5 * self.problem.start_speed_mps ** 2
        for k in range(self.n_cells):
            v = math.sqrt(2.0 * max(e[k], 0.0))
            a = min(trac(v) - static[k] - quad[k] * v * v, a_max)
            e[k + 1] = min(e[k] + self.ds_m * a, top[k + 1])
        return np.array(e)

    @cached_property
    def minimum_running_time_s(self) -> float:
        v = np.sqrt(2.0 * np.maximum(self.ceiling_e, 0.0))
        if np.any(v[1:-1] <= 1e-6):
            raise InfeasibleError(f"{self.problem.vehicle.name} stalls on "
                                  f"{self.problem.line.name}: no profile reaches the stop")
        return float(np.sum(2.0 * self.ds_m / (v[:-1] + v[1:])))

    @cached_property
    def sections(self) -> list[tuple[int, int, float]]:
        """Speed-limit sections of the line as (first cell, end cell, top cap [m/s])."""
        starts = [s for s in self.problem.line.speed_limits_mps.starts_m if s < self.s_m[-1]]
        cells = sorted({int(round(s / self.ds_m)) for s in starts} | {0})
        cells = [c for c in cells if c < self.n_cells]
        bounds = cells + [self.n_cells]
        out = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b > a:
                out.append((a, b, float(np.max(self.cap_mps[a:b + 1]))))
        return out

    @cached_property
    def net_offset_j(self) -> float:
        """What the fitness adds to the net energy (objective "net"; 0 otherwise): r eta_b
        times the kinetic energy at the start plus the descent's work -sum R_c ds (when
        positive), about the most the net energy can fall below zero."""
        if not self.net:
            return 0.0
        descent = -float(np.sum(self.static[:-1])) * self.ds_m * self.m_eff_kg
        start = self.m_eff_kg * 0.5 * self.problem.start_speed_mps ** 2
        return self.regen_credit * max(descent + start, 0.0)

    @cached_property
    def energy_scale_j(self) -> float:
        """E_ref of the penalties: the traction work of the fastest profile."""
        force = self.m_eff_kg * self.cell_force(self.ceiling_e)
        return float(np.sum(np.maximum(force, 0.0)) * self.ds_m)
