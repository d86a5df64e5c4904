"""Errors cross process boundaries (sweep workers, process pools) with their fields intact:
a bad input met in a worker reaches the user as the same clear error, not as a broken pool."""
from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest

from metro_ato.errors import DataFileError, ParameterError


def _bad_gain() -> None:
    raise ParameterError("beta_per_s", -1.0, "a gain > 0", "TerminalSlidingModeParams")


@pytest.mark.parametrize("error", [
    ParameterError("beta_per_s", -1.0, "a gain > 0", "TerminalSlidingModeParams"),
    ParameterError("dt_s", 0.0, "a step > 0 s"),
    DataFileError("line.yaml", "gradients[3]", "<missing>", "a number in per mille"),
])
def test_errors_pickle_with_their_fields(error):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error)
    assert back.field == error.field and back.value == error.value


def test_a_worker_s_parameter_error_reaches_the_caller():
    with ProcessPoolExecutor(1) as pool:
        with pytest.raises(ParameterError, match="TerminalSlidingModeParams.beta_per_s = -1.0"):
            pool.submit(_bad_gain).result()
