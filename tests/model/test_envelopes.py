"""The Qingdao envelopes give the values of docs/MODEL.md and are continuous (Eq. 2, 4, 6)."""
import numpy as np
import pytest

KMH = 1 / 3.6


def kn(envelope, v_kmh):
    return float(envelope.force_n(v_kmh * KMH)) / 1e3


@pytest.mark.parametrize("v_kmh, expected_kn", [(0, 203), (30, 203), (51.5, 203),
                                                (51.5001, 200.24), (80, 85.4), (90, 63.2)])
def test_traction_envelope_values(qingdao, v_kmh, expected_kn):
    vehicle, _, _ = qingdao
    assert kn(vehicle.traction, v_kmh) == pytest.approx(expected_kn, abs=0.05)


@pytest.mark.parametrize("v_kmh, expected_kn", [(0, 166), (77, 166), (77.0001, 164.10),
                                                (90, 129.1)])
def test_braking_envelope_values(qingdao, v_kmh, expected_kn):
    vehicle, _, _ = qingdao
    assert kn(vehicle.braking, v_kmh) == pytest.approx(expected_kn, abs=0.05)


@pytest.mark.parametrize("which, breakpoint_kmh", [("traction", 51.5), ("braking", 77.0)])
def test_envelopes_are_continuous_and_non_increasing(qingdao, which, breakpoint_kmh):
    vehicle, _, _ = qingdao
    env = getattr(vehicle, which)
    v = np.linspace(0, 90, 90001) * KMH
    force = env.force_n(v)
    steps = np.abs(np.diff(force))
    # the only jump is at the breakpoint and it is the paper's rounding: under 1.5 %
    jump = kn(env, breakpoint_kmh) - kn(env, breakpoint_kmh + 1e-6)
    assert 0 < jump < 0.015 * kn(env, breakpoint_kmh)
    assert np.sort(steps)[-2] < 20.0  # N per 0.001 km/h elsewhere: no other discontinuity
    assert np.all(np.diff(force) <= 1e-9)


def test_davis_resistance_at_80_kmh(qingdao):
    vehicle, _, _ = qingdao
    assert float(vehicle.davis.force_n(80 * KMH)) / 1e3 == pytest.approx(17.605, abs=0.01)
    assert vehicle.effective_mass_kg == pytest.approx(339_600 * 1.08)
