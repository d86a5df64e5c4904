"""The tuning procedure's training set and search (metro_ato.control.tuning)."""
import numpy as np
import pytest

from metro_ato.control.tuning import (SEARCH_SPACES, TRAINING_SECTIONS, TRAINING_TRAINS,
                                      _draw, _is_choice, _perturb, is_training)
from metro_ato.sweep.scenario import interval, stop_count


def _descent_m(line, steeper_than_permille: float = -15.0) -> float:
    """Metres of `line` steeper downhill than the given gradient (1 m samples)."""
    x = np.arange(0.0, line.length_m, 1.0)
    return float(np.count_nonzero(line.gradient_permille_at(x) < steeper_than_permille))


@pytest.mark.parametrize("line_name", sorted(TRAINING_SECTIONS))
def test_every_training_train_has_a_steep_descent(line_name):
    """The criterion the training set documents: each train trains on one section with at
    least 500 m steeper than -15 per mille, and every section exists in its direction."""
    assert line_name in TRAINING_TRAINS
    descents = []
    for direction, section in TRAINING_SECTIONS[line_name]:
        assert 0 <= section < stop_count(line_name, direction) - 1
        descents.append(_descent_m(interval(line_name, section, section + 1, direction)))
    assert max(descents) >= 500.0, descents


def test_is_training_names_the_direction():
    assert is_training("ttobench:CN_Songjiazhuang_Yizhuang", "up", 1)
    assert not is_training("ttobench:CN_Songjiazhuang_Yizhuang", "down", 1)
    assert is_training("ttobench:CN_Songjiazhuang_Yizhuang", "down", 2)  # 11 -> 10
    assert not is_training("ttobench:CN_Songjiazhuang_Yizhuang", "up", 2)  # held out
    assert not is_training("ttobench:00_reference", "up", 0)


@pytest.mark.parametrize("name", sorted(SEARCH_SPACES))
def test_draws_and_perturbations_stay_in_the_search_space(name):
    space = SEARCH_SPACES[name]
    rng = np.random.default_rng(7)
    for _ in range(50):
        sample = _perturb(space, _draw(space, rng), 1.0, rng)
        assert set(sample) == set(space)
        for key, spec in space.items():
            if _is_choice(spec):
                assert sample[key] in spec
            else:
                assert spec[0] <= sample[key] <= spec[1], (key, sample[key])
