"""The decoder's per-track tables (`decoding.cell_tables`) and the in-place steps of the
track's force look-ups: a candidate decodes alike alone or in a population, the tables are
built once per track, and cell_force leaves its input alone."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.io import load_interval, load_train
from metro_ato.planning import PlanningProblem
from metro_ato.planning import driving_law
from metro_ato.planning.decoding import Encoding, cell_tables, decode
from metro_ato.sim.modes import Mode

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"


@pytest.fixture(scope="module")
def problem() -> PlanningProblem:
    """Yizhuang 8 -> 9: pieces followed by lower limits (coasts carried across a drop)."""
    return PlanningProblem(load_train("ttobench:CN_Beijing_Subway"),
                           load_interval(YIZHUANG, 8, 9), 141.3, speed_limit="line")


def test_a_candidate_decodes_alike_alone_and_in_a_population(problem):
    enc = Encoding.for_track(problem.track)
    u = np.random.default_rng(5).random((9, enc.dim))
    u[:3, 2 * enc.n_pieces:-1] = 1.0       # x2 at every drop: coasts across the drops
    u[0, enc.n_pieces:2 * enc.n_pieces] = 0.0
    batch, modes = decode(problem, u, modes=True)
    assert len(set(batch.energy_j.round(3))) == len(u)   # nine different profiles
    for i in range(len(u)):
        one, one_modes = decode(problem, u[i], modes=True)
        assert np.array_equal(one.e[0], batch.e[i])
        assert np.array_equal(one.a_mps2[0], batch.a_mps2[i])
        assert np.array_equal(one_modes[0], modes[i])
        # the sums over the cells may be taken in another order for one row
        assert one.energy_j[0] == pytest.approx(batch.energy_j[i], rel=1e-12)
        assert one.time_s[0] == pytest.approx(batch.time_s[i], rel=1e-12)


def test_the_tables_are_built_once_per_track_and_shared_across_trip_times(problem):
    tables = cell_tables(problem.track)
    assert cell_tables(problem.track) is tables
    assert cell_tables(problem.with_trip_time(150.0).track) is tables
    n, law = problem.track.n_cells, tables.law
    assert law.n_cells == len(law.piece_of) == len(law.slope) == len(law.drop_end) == n
    assert len(law.curve_e) == len(law.curve_v) == n + 1
    enc = tables.enc
    assert [law.drop_end[b - 1] for _, b, _ in enc.pieces] == [
        i in enc.drops for i in range(enc.n_pieces)]
    assert [law.piece_of[a] for a, _, _ in enc.pieces] == list(range(enc.n_pieces))


def test_cell_force_leaves_its_input_alone_and_takes_integer_paths(problem):
    track = problem.track
    e = np.linspace(0.0, 100.0, track.n_cells + 1)
    e[-1] = 0.0
    before = e.copy()
    force = track.cell_force(e)
    assert np.array_equal(e, before)
    ints = np.round(e).astype(int)
    assert np.array_equal(track.cell_force(ints), track.cell_force(ints.astype(float)))
    v = np.array([3.0, 7.5])
    assert np.array_equal(track.resistance(4, v),
                          [track.resistance(4, np.float64(x)) for x in v])
    assert force.shape == (track.n_cells,)


def test_the_driving_law_writes_the_mode_codes_of_sim_mode():
    assert (driving_law.TRACTION, driving_law.CRUISE, driving_law.COAST, driving_law.BRAKE) == (
        Mode.TRACTION, Mode.CRUISE, Mode.COAST, Mode.BRAKE)
