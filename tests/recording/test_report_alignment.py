"""A recorded run's commands are put on the steps they answer: steps the plant drove without
a command (a dead or lagging controller) stay empty instead of shifting the series."""
from __future__ import annotations

import numpy as np

from metro_ato.analysis.report import commands_by_step


def _rows(steps, values):
    """Command rows (step, t_s, a_cmd, s_ref, v_ref, status)."""
    return np.array([[k, 0.01 * k, a, 0.0, 0.0, 0.0] for k, a in zip(steps, values)])


def test_commands_land_on_their_steps_and_gaps_stay_empty():
    rows = _rows([-2, -1, 0, 1, 2, 6, 7], [9, 9, 0.1, 0.2, 0.3, 0.7, 0.8])
    out = commands_by_step(rows, 9)
    assert out.shape == (9, 6)
    np.testing.assert_array_equal(out[[0, 1, 2, 6, 7], 2], [0.1, 0.2, 0.3, 0.7, 0.8])
    assert np.all(np.isnan(out[[3, 4, 5, 8]]))  # the lead (t < 0) is not a trip step


def test_the_last_command_recorded_for_a_step_wins():
    rows = _rows([0, 1, 1, 2, 1], [0.1, 0.2, 0.25, 0.3, 0.26])
    np.testing.assert_array_equal(commands_by_step(rows, 3)[:, 2], [0.1, 0.26, 0.3])


def test_commands_past_the_last_state_and_no_commands_at_all():
    assert np.all(np.isnan(commands_by_step(np.empty((0, 6)), 4)))
    out = commands_by_step(_rows([0, 5, 9], [0.1, 0.5, 0.9]), 3)
    assert out[0, 2] == 0.1 and np.all(np.isnan(out[1:]))
