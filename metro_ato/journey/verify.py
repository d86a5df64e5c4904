"""Drive planned profiles through the project's simulator and check them (metro_ato.sim).

A plan states its speed at every grid point and, in each cell, one constant control: a
traction or braking factor mu of the envelope (Eq. 3, 5). The re-simulation drives each cell
from the simulated state at its start with the one factor that carries the train to the
plan's speed at the cell's end (the cell's mean force need, the simulator's resistance
averaged along the cell, over the envelope averaged along it, corrected once by the end speed
it reaches). Where the plan's speed at a cell end is the safety limit, the train holds that
speed once it has reached it (the cruising mode of Sec. 6.3), as a train at the limit does,
instead of letting a constant control carry it over the limit inside the cell. The last cell
into a stop is driven in STOP_PIECES pieces of its own constant deceleration, where the
running time is most sensitive to the stopping point. `simulate_phases` runs at a time step
of RESIM_STEP_S (forces from the simulated state at every step, the line's gradients where
the train is). The simulated running time and traction energy (Eq. 11-13) are compared with
what the plan states, the factor with 1 (`simulate_phases` refuses mu > 1: a cell that needs
more is driven at 1 and reported), and the simulated speed with the safety limit of the whole
journey line (Sec. 4.1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from metro_ato.journey.planner import JourneyPlan
from metro_ato.metrics import traction_energy_j
from metro_ato.model.dynamics import (max_braking_force_n, max_traction_force_n,
                                      total_resistance_n)
from metro_ato.model.line import Line
from metro_ato.model.vehicle import Vehicle
from metro_ato.profile import SpeedProfile
from metro_ato.safety import compute_safety_limits
from metro_ato.safety.limits import SpeedCurve
from metro_ato.sim import Mode, Phase, Run, simulate_phases


CELL_SAMPLES = 256    # sub-cells of the means along a planned cell
RESIM_STEP_S = 0.01   # time step of the re-simulation
STOP_PIECES = 8       # the last cell into a stop is driven in this many pieces
CRUISE_TOL_MPS = 1e-9  # a train this close to the plan's speed at the limit holds it
END_SPEED_TOL_MPS = 1e-9  # a cell's simulated end speed this close to the plan's is kept
SPEED_ROUNDING_MPS = 1e-9  # below this, a speed above the limit is the rounding of the two
AT_LIMIT_MPS = 1e-4    # a planned speed this close to the safety limit is at the limit


@dataclass(frozen=True)
class Resimulation:
    """A journey's plan against its cell-by-cell re-simulation."""
    planned_time_s: float
    planned_energy_j: float
    simulated_time_s: float
    simulated_energy_j: float
    worst_control_factor: float   # largest mu the plan needs (> 1: beyond the envelope)
    min_safety_margin_mps: float  # least safety limit - simulated speed
    end_error_m: float = 0.0      # where the simulated run ends - the plan's end (< 0: short)

    @property
    def above_limit(self) -> bool:
        """Whether the simulated train goes above the safety limit anywhere (by more than
        the rounding of a planned speed at the limit against the limit curve)."""
        return self.min_safety_margin_mps < -SPEED_ROUNDING_MPS

    @property
    def time_error(self) -> float:
        return self.simulated_time_s / self.planned_time_s - 1.0

    @property
    def energy_error(self) -> float:
        return self.simulated_energy_j / max(self.planned_energy_j, 1.0) - 1.0


def resimulate(vehicle: Vehicle, line: Line, profile: SpeedProfile, planned_energy_j: float,
               limit: SpeedCurve, offset_m: float = 0.0,
               dt_s: float = RESIM_STEP_S) -> Resimulation:
    """Drive `profile` (positions 0.. on `line`) cell by cell; `limit` is read at
    `offset_m` + position."""
    s, v = profile.s_m - profile.s_m[0], profile.v_mps
    moving_end = v[-1] > 1e-6     # a leg that ends at a passing point: stop at its end
    worst = max(cell_control(vehicle, line, s[k:k + 2], v[k:k + 2])[0]
                for k in range(len(s) - 1))
    if not moving_end:   # the stop: the last cell's own constant deceleration, in pieces
        frac = np.linspace(0.0, 1.0, STOP_PIECES + 1)[1:-1]
        s = np.concatenate([s[:-1], s[-2] + frac * (s[-1] - s[-2]), s[-1:]])
        v = np.concatenate([v[:-1], np.sqrt(v[-2] ** 2 * (1.0 - frac)), v[-1:]])
    cap = limit.at(s + offset_m)
    parts, v_now = [], float(v[0])
    for k in range(len(s) - 1):
        last = k == len(s) - 2
        end = float(s[k + 1]) if not last or moving_end else float("inf")
        phases = cell_phases(vehicle, line, s[k:k + 2], np.array([v_now, v[k + 1]]), end,
                             bool(v[k + 1] >= cap[k + 1] - AT_LIMIT_MPS))
        run = drive_cell(vehicle, line, phases, dt_s, v_now, float(s[k]), float(v[k + 1]))
        parts.append(run)
        v_now = float(run.v_mps[-1])
        if run.stopped and not last:
            break   # stopped short of the plan's next point: the time and margin say so
    t = np.concatenate([[0.0]] + [np.diff(r.t_s) for r in parts]).cumsum()
    s_run = np.concatenate([parts[0].s_m[:1]] + [r.s_m[1:] for r in parts])
    v_run = np.concatenate([parts[0].v_mps[:1]] + [r.v_mps[1:] for r in parts])
    traction = np.concatenate([r.traction_n[:-1] for r in parts] + [parts[-1].traction_n[-1:]])
    margin = float(np.min(limit.at(s_run + offset_m) - v_run))
    time_s, end_m = float(t[-1]), float(s_run[-1] - s[-1])
    last = parts[-1]
    if not moving_end and last.message == "line end reached" and last.a_mps2[-1] < 0.0:
        # still moving at the stop: the brake stops it beyond, in this time and distance
        v_end, decel = float(last.v_mps[-1]), -float(last.a_mps2[-1])
        time_s += v_end / decel
        end_m += v_end ** 2 / (2.0 * decel)
    return Resimulation(profile.running_time_s, planned_energy_j, time_s,
                        traction_energy_j(s_run, traction), worst, margin, end_m)


def drive_cell(vehicle: Vehicle, line: Line, phases: list[Phase], dt_s: float, v0_mps: float,
               s0_m: float, v_end_mps: float) -> Run:
    """The run of one cell's `phases`; a constant traction or braking factor that misses the
    plan's end speed `v_end_mps` by more than END_SPEED_TOL_MPS is corrected once (Newton on
    v^2 at the end, whose derivative in mu is 2 ds F / m_eff, F the envelope met)."""
    run = simulate_phases(vehicle, line, phases, dt_s=dt_s, v0_mps=v0_mps, s0_m=s0_m)
    phase = phases[0]
    miss = v_end_mps ** 2 - float(run.v_mps[-1]) ** 2
    if (len(phases) > 1 or phase.mode not in (Mode.TRACTION, Mode.BRAKE) or phase.mu <= 0.0
            or run.stopped or abs(v_end_mps - float(run.v_mps[-1])) <= END_SPEED_TOL_MPS):
        return run
    force = run.traction_n if phase.mode == Mode.TRACTION else -run.braking_n
    envelope_n = float(np.mean(force[:-1])) / phase.mu
    if abs(envelope_n) < 1e-9:
        return run
    ds = float(run.s_m[-1] - run.s_m[0])
    mu = phase.mu + miss * vehicle.effective_mass_kg / (2.0 * ds * envelope_n)
    retry = Phase(phase.mode, min(max(mu, 0.0), 1.0), until_s_m=phase.until_s_m)
    return simulate_phases(vehicle, line, [retry], dt_s=dt_s, v0_mps=v0_mps, s0_m=s0_m)


def cell_phases(vehicle: Vehicle, line: Line, s_m: np.ndarray, v_mps: np.ndarray,
                end_m: float, at_limit: bool) -> list[Phase]:
    """The driving of one cell from the simulated speed v_mps[0] to the plan's v_mps[1] by
    `end_m`: the constant control of `cell_control`, except where the plan's speed at the
    cell end is the safety limit (`at_limit`): there the train holds that speed (the cruise
    mode) once it has reached it, as a train cruising at the limit does."""
    hold = Phase(Mode.CRUISE, until_s_m=end_m, cruise_v_mps=float(v_mps[1]))
    if at_limit and abs(v_mps[1] - v_mps[0]) <= CRUISE_TOL_MPS:
        return [hold]
    mu, mode = cell_control(vehicle, line, s_m, v_mps)
    if at_limit and v_mps[0] < v_mps[1]:
        return [Phase(mode, min(mu, 1.0), until_s_m=end_m, until_v_mps=float(v_mps[1])), hold]
    return [Phase(mode, min(mu, 1.0), until_s_m=end_m)]


def cell_control(vehicle: Vehicle, line: Line, s_m: np.ndarray,
                 v_mps: np.ndarray) -> tuple[float, Mode]:
    """(mu, mode) of the constant control that carries the train over the cell s_m (two
    points) from v_mps[0] to v_mps[1]: the mean force need m(1+gamma) a + R over the cell
    (Eq. 1), over the mean envelope along it (Eq. 2-5)."""
    ds = float(s_m[1] - s_m[0])
    accel = (v_mps[1] ** 2 - v_mps[0] ** 2) / (2.0 * ds)
    need = float(vehicle.effective_mass_kg * accel
                 + cell_mean_resistance_n(vehicle, line, s_m, v_mps)[0])
    if need > 1e-6:
        envelope = cell_mean_force_n(max_traction_force_n, vehicle, line, s_m, v_mps)[0]
        return need / max(float(envelope), 1e-9), Mode.TRACTION
    if need < -1e-6:
        envelope = cell_mean_force_n(max_braking_force_n, vehicle, line, s_m, v_mps)[0]
        return -need / max(float(envelope), 1e-9), Mode.BRAKE
    return 0.0, Mode.COAST


def cell_mean_force_n(force_n, vehicle: Vehicle, line: Line, s_m: np.ndarray,
                      v_mps: np.ndarray, samples: int = CELL_SAMPLES) -> np.ndarray:
    """Mean of `force_n(vehicle, line, s, v)` over each cell [s_k, s_k+1] of a profile, by
    the midpoint rule on `samples` sub-cells, v^2 linear in s inside a cell (constant
    acceleration), gradient changes inside a cell included."""
    frac = (np.arange(samples) + 0.5) / samples
    s0, s1 = s_m[:-1, None], s_m[1:, None]
    e0, e1 = v_mps[:-1, None] ** 2, v_mps[1:, None] ** 2
    s = s0 + frac * (s1 - s0)
    v = np.sqrt(np.maximum(e0 + frac * (e1 - e0), 0.0))
    return force_n(vehicle, line, s.ravel(), v.ravel()).reshape(s.shape).mean(axis=1)


def cell_mean_resistance_n(vehicle: Vehicle, line: Line, s_m: np.ndarray, v_mps: np.ndarray,
                           samples: int = CELL_SAMPLES) -> np.ndarray:
    """Mean of the resistance (Eq. 4-7) over each cell of a profile (`cell_mean_force_n`)."""
    return cell_mean_force_n(total_resistance_n, vehicle, line, s_m, v_mps, samples)


def verify_plan(plan: JourneyPlan, vehicle: Vehicle | None = None) -> list[Resimulation]:
    """Every leg of `plan` re-simulated against the journey line's safety limit."""
    vehicle = vehicle or plan.template.vehicle
    limit = compute_safety_limits(vehicle, plan.journey.line).safety
    return [resimulate(vehicle, plan.journey.line.between(leg.start_m, leg.leg.end_m),
                       leg.profile, leg.energy_j, limit, leg.start_m) for leg in plan.legs]
