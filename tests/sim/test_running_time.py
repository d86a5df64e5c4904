"""Minimum running time: the distance-domain ceiling against an independent time-domain run."""
import glob

import numpy as np
import pytest

from metro_ato.io import load_line, load_train
from metro_ato.safety import compute_safety_limits
from metro_ato.sim import Mode, Phase, flat_out_run, minimum_running_time_s, simulate_phases
from tests.conftest import TTOBENCH

KMH = 1 / 3.6


def _bisect(lo, hi, too_early, iterations=24):
    """Largest switch position for which `too_early(x)` is still True (monotone)."""
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if too_early(mid) else (lo, mid)
    return lo


def independent_flat_out_qingdao(vehicle, line, dt_s=0.05):
    """Hand-built fastest run: full traction, full brake to 70 km/h reached at 900 m, cruise,
    full brake to a stop at 2045 m (the 65 km/h limit from 1831 m is not binding: checked);
    each switch point found by bisection on a time-domain simulation."""
    def run(x1, x2=None):
        phases = [Phase(Mode.TRACTION, until_s_m=x1), Phase(Mode.BRAKE, until_v_mps=70 * KMH)]
        if x2 is not None:
            phases += [Phase(Mode.CRUISE, until_s_m=x2), Phase(Mode.BRAKE)]
        return simulate_phases(vehicle, line, phases, dt_s=dt_s)

    x1 = _bisect(500, 899, lambda x: run(x).s_m[-1] <= 900.0)

    def early(x):
        r = run(x1, x)
        return r.stopped and r.s_m[-1] <= 2045.0

    x2 = _bisect(1000, 2040, early)
    final = run(x1, x2)
    assert final.stopped and abs(final.s_m[-1] - 2045.0) < 0.05
    assert np.all(final.v_mps <= line.speed_limit_mps_at(final.s_m) + 1e-6)
    return final.running_time_s


def test_qingdao_line_limit_minimum_matches_independent_time_domain_run(qingdao):
    vehicle, line, _ = qingdao
    ceiling = minimum_running_time_s(vehicle, line)
    independent = independent_flat_out_qingdao(vehicle, line)
    assert ceiling == pytest.approx(142.5, abs=0.6)
    assert ceiling == pytest.approx(independent, rel=0.01)


def test_safety_limit_makes_the_fastest_run_longer(qingdao):
    vehicle, line, limits = qingdao
    line_only = minimum_running_time_s(vehicle, line)
    safe = minimum_running_time_s(vehicle, line, limits.safety)
    assert safe > line_only + 0.5


def test_flat_out_run_stays_under_its_limit_and_stops(qingdao):
    vehicle, line, limits = qingdao
    run = flat_out_run(vehicle, line, limits.safety)
    assert run.v_mps[0] == 0 and run.v_mps[-1] == 0
    assert run.s_m[-1] == pytest.approx(line.length_m)
    assert np.all(run.v_mps <= limits.safety.at(run.s_m) + 1e-9)
    assert run.running_time_s == pytest.approx(minimum_running_time_s(vehicle, line,
                                                                      limits.safety))


def test_ceiling_converges_with_the_step(qingdao):
    vehicle, line, _ = qingdao
    coarse = minimum_running_time_s(vehicle, line, step_m=2.0)
    fine = minimum_running_time_s(vehicle, line, step_m=0.25)
    assert coarse == pytest.approx(fine, rel=2e-3)


TRACKS = sorted(glob.glob(str(TTOBENCH / "tracks" / "*.json")))
TRAINS = sorted(glob.glob(str(TTOBENCH / "trains" / "*.json")))


def test_ttobench_folder_is_complete():
    assert len(TRACKS) >= 3 and len(TRAINS) >= 2


@pytest.mark.parametrize("track", TRACKS, ids=lambda p: p.rsplit("/", 1)[-1])
def test_every_ttobench_interval_gets_a_minimum_running_time(track):
    line = load_line(track)
    for train_path in TRAINS:
        vehicle = load_train(train_path)
        for i in range(len(line.stations) - 1):
            interval = line.interval(i, i + 1)
            t_line = minimum_running_time_s(vehicle, interval)
            top = min(vehicle.max_speed_mps, max(interval.speed_limits_mps.values))
            assert np.isfinite(t_line) and t_line > interval.length_m / top
            if interval.length_m < 6000:  # the safety limit on the short ones (time budget)
                limits = compute_safety_limits(vehicle, interval, grid_step_m=2.0)
                assert minimum_running_time_s(vehicle, interval, limits.safety) >= t_line - 1e-6
