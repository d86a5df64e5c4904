"""ATSMC+DOB's lag shaping (control/smc.py `lag_shaping`): the plan's force reaches the train
through the lag as its centred mean, and the plan the errors are taken against moves with it."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.control.smc import lag_shaping
from metro_ato.plant.actuator import lag_factor

DT, LAG, H = 0.01, 0.4, 40


def _kinematics(force):
    """Speed and position at the grid's points of a train whose acceleration is `force`."""
    f = np.asarray(force)
    v = np.concatenate(([0.0], np.cumsum(f) * DT))
    s = np.concatenate(([0.0], np.cumsum((v[:-1] + 0.5 * f * DT) * DT)))
    return s[:-1], v[:-1]


def _lagged(force, command):
    """The lag's output when it is given f(t + tau) plus the shaping's correction."""
    f = np.asarray(force)
    ahead = np.concatenate((f[H:], np.full(H, f[-1])))
    u = ahead + np.asarray(command)
    alpha, z = lag_factor(LAG, DT), np.empty(len(f))
    z_prev = f[0]
    for k, u_k in enumerate(u):
        z_prev = z[k] = z_prev + alpha * (u_k - z_prev)
    return z


def test_a_step_of_the_force_reaches_the_train_as_a_centred_ramp():
    force = [0.9] * 500 + [0.3] * 500 + [0.0] * 500
    s, v = _kinematics(force)
    shape = lag_shaping(force, s.tolist(), v.tolist(), LAG, DT)
    z = _lagged(force, shape.command_mps2)
    # the mean over 2 h + 1 samples, the ends at half weight: a ramp over 2 tau
    ramp = np.clip((np.arange(1500) - (500 - H - 0.5)) / (2 * H), 0.0, 1.0)
    second = np.clip((np.arange(1500) - (1000 - H - 0.5)) / (2 * H), 0.0, 1.0)
    expected = 0.9 - 0.6 * ramp - 0.3 * second
    assert np.max(np.abs(z - expected)) < 1e-9
    # away from the steps nothing changes: no correction, no offset
    for k in (200, 750, 1300):
        assert shape.command_mps2[k] == pytest.approx(0.0, abs=1e-12)
        assert shape.speed_mps[k] == pytest.approx(0.0, abs=1e-12)


def test_the_offsets_are_what_the_ramp_does_to_the_speed():
    force = [0.9] * 500 + [0.3] * 500 + [0.0] * 500
    s, v = _kinematics(force)
    shape = lag_shaping(force, s.tolist(), v.tolist(), LAG, DT)
    z = _lagged(force, shape.command_mps2)
    _, v_z = _kinematics(z)
    # the ramp's speed off the plan's, against the offset (the mean of v): the same
    # transient, about -0.6 tau / 4 at the step, none once the ramp is over (from 2 tau on:
    # before, the mean reaches back to the standstill the series is continued with)
    off = np.asarray(shape.speed_mps)
    assert np.max(np.abs((v_z - v) - off)[2 * H:]) < 2e-3
    assert min(off) == pytest.approx(-0.6 * LAG / 4, rel=0.05)
    assert abs(shape.speed_mps[700]) < 1e-12 and abs(v_z[700] - v[700]) < 1e-9


def test_the_line_offsets_vanish_at_each_cell_end(scenario, planned_147):
    """Under the plan's force the train meets the line's resistance where it is, the plan its
    cells' mean: their kinetic energies part inside a cell and agree at its end."""
    from metro_ato.control import ReferenceTable
    from metro_ato.control.smc import LineResistance, line_speed_offsets
    from metro_ato.model.tables import TrainTables

    vehicle, line, _ = scenario
    ref = ReferenceTable.from_profile(planned_147, 0.01)
    tables = TrainTables(vehicle, line)
    known, booked = LineResistance(tables), LineResistance(tables, ref.cells_s_m)
    s, v, _, _ = ref.samples()
    off = np.asarray(line_speed_offsets(s, v, ref.cells_s_m, known, booked))
    s = np.asarray(s)
    assert np.max(np.abs(off)) > 1e-3  # the Qingdao line has gradient steps inside cells
    # ... and they close again at the cells' ends (the last sample before each boundary: the
    # work of the difference over the whole cell, less its last 10 ms, is about zero)
    last = np.searchsorted(s, np.asarray(ref.cells_s_m[1:-1]), side="left") - 1
    last = last[last > 0]
    assert np.max(np.abs(off[last])) < min(0.2 * np.max(np.abs(off)), 2e-3)
