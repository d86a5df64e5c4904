"""The coast-mode encoding's pieces, the continuous coast point and the decoder's braking
(onto a lower limit, only for the braking curve)."""
from __future__ import annotations

import numpy as np
import pytest

from metro_ato.io import load_interval, load_line, load_train
from metro_ato.planning import PlanningProblem, decoding
from metro_ato.planning.decoding import (GRADE_SPLIT_MPS2, MIN_PIECE_M, NO_COAST, Encoding,
                                         decode)
from metro_ato.sim.modes import Mode
from metro_ato.sweep.scenario import oriented

YIZHUANG = "ttobench:CN_Songjiazhuang_Yizhuang"
BEIJING = "ttobench:CN_Beijing_Subway"


@pytest.fixture(scope="module")
def beijing():
    return load_train(BEIJING)


def _problem(train, section: int, trip_time_s: float) -> PlanningProblem:
    return PlanningProblem(train, load_interval(YIZHUANG, section, section + 1), trip_time_s,
                           speed_limit="line")


def test_pieces_tile_the_sections_and_cut_at_large_gradient_changes(beijing):
    track = _problem(beijing, 2, 136.0).track
    enc = Encoding.for_track(track)
    # 2 -> 3: the 22.2 m/s section holds a long descent and the flat after it (cell 90).
    assert (1, 90, track.sections[1][2]) in enc.pieces
    assert (90, 191, track.sections[1][2]) in enc.pieces
    assert enc.dim == 2 * enc.n_pieces + len(enc.drops) + 1
    min_cells = round(MIN_PIECE_M / track.ds_m)
    for a, b, top in track.sections:
        inside = [p for p in enc.pieces if a <= p[0] < b]
        assert inside[0][0] == a and inside[-1][1] == b
        assert all(p[2] == top for p in inside)
        assert all(q[0] == p[1] for p, q in zip(inside[:-1], inside[1:]))
        if len(inside) > 1:
            assert all(p[1] - p[0] >= min_cells for p in inside)
            for p in inside[1:]:   # every cut is at a gradient change of at least the step:
                c = p[0]              # a step, or between the means of min_cells either side
                before = track.static[max(c - min_cells, a):c].mean()
                after = track.static[c:min(c + min_cells, b)].mean()
                assert max(abs(track.static[c] - track.static[c - 1]),
                           abs(after - before)) >= GRADE_SPLIT_MPS2 - 1e-12
    tops = [p[2] for p in enc.pieces]
    assert enc.drops == tuple(i for i in range(len(tops) - 1) if tops[i + 1] < tops[i] - 1e-6)


def test_a_descent_turning_into_a_climb_in_small_steps_is_cut_at_the_valley_foot(monkeypatch):
    # Stadelhofen 1 -> 0 (run down): a 22-25 per mille descent from 150 m turns into a climb
    # to 32 per mille by 500 m in steps of 1-3 per mille, no step near GRADE_SPLIT_MPS2.
    line = oriented(load_line("ttobench:CH_Stadelhofen_Altstetten"), "down").interval(2, 3)
    track = PlanningProblem(load_train("ttobench:CH_Stadler_FLIRT_TPF"), line, 110.0,
                            speed_limit="line").track
    first_section_end = track.sections[0][1]
    assert np.abs(np.diff(track.static[:first_section_end])).max() < GRADE_SPLIT_MPS2
    # the valley cut: at the foot, the lowest point of the static resistance's work
    work = np.concatenate([[0.0], np.cumsum(track.static[:first_section_end])])
    foot = int(np.argmin(work))
    assert [p[0] for p in Encoding.for_track(track).pieces][:3] == [0, foot, first_section_end]
    assert track.static[foot - 1] < 0.0 < track.static[foot] and abs(foot - 40) <= 2
    monkeypatch.setattr(decoding, "VALLEY_J_PER_KG", 0.0)   # without it: cuts at steps only
    assert [p[0] for p in Encoding.for_track(track).pieces][:2] == [0, first_section_end]
    monkeypatch.setattr(decoding, "SPLIT_WINDOW", True)    # and between 200 m means
    cuts = [p[0] for p in Encoding.for_track(track).pieces]
    turn = int(np.argmax(np.diff(track.static[:first_section_end]) > 0.0)) + 1
    assert any(abs(c - 40) <= 2 for c in cuts) and 15 <= turn <= 40


@pytest.mark.parametrize("depth_j_per_kg, cuts", [(20.0, [0, 30, 60]), (31.0, [0, 60])])
def test_the_valley_cut_needs_the_depth_on_both_sides_and_long_enough_pieces(depth_j_per_kg,
                                                                                cuts):
    # 30 cells of 10 m down at 0.1 m/s^2 net, 30 up at 0.15: W falls 30 J/kg, rises 45
    static = np.concatenate([np.full(30, -0.1), np.full(30, 0.15)])
    split = decoding._split_at_valleys(static, 0, 60, 10.0, depth_j_per_kg, min_cells=20)
    assert [a for a, _ in split] + [split[-1][1]] == cuts
    # a foot closer to an end than min_cells is not cut; nor with the cut off
    assert decoding._split_at_valleys(static, 0, 60, 10.0, 20.0, min_cells=31) == [(0, 60)]
    assert decoding._split_at_valleys(static, 0, 60, 10.0, 0.0, min_cells=20) == [(0, 60)]


def test_coasting_onto_a_small_limit_drop_brakes_gently_and_holds_the_limit(beijing):
    """8 -> 9: coasting at 19.4 m/s into the drop to 19.17 m/s (x1), the train meets the new
    limit without falling below it and driving back up."""
    problem = _problem(beijing, 8, 141.3)
    track = problem.track
    enc = Encoding.for_track(track)
    drop = next(i for i in enc.drops if enc.pieces[i][2] > enc.pieces[i + 1][2] + 2.0)
    start, end, _ = enc.pieces[drop]
    low = enc.pieces[drop + 1][2]
    s = enc.n_pieces
    u = np.ones(enc.dim)
    u[s:2 * s] = 0.0                  # coast from the start of every piece ...
    u[s] = NO_COAST                   # ... but the first: drive off
    u[s + drop] = (36.0 - start) / (end - start)   # coast after about 360 m
    u[s + drop + 1] = 12.5 / (enc.pieces[drop + 1][1] - enc.pieces[drop + 1][0])
    u[2 * s:2 * s + len(enc.drops)] = 0.0          # x1 at every drop
    u[-1] = 0.5
    batch = decode(problem, u[None])
    v, a = batch.v_mps[0], batch.a_mps2[0]
    assert v[end - 3] > low + 0.02                  # it arrives above the lower limit
    # It does not fall below the new limit and drive back up (following the braking curve's
    # slope it fell to 19.01 m/s and then drove at 0.24 m/s^2); the piece boundary is one cell
    # after the limit's grid point, so the coast goes on over that cell (2 cm/s).
    assert np.all(v[end:end + 5] >= low - 0.03)
    assert np.all(a[end:end + 5] <= 0.05)
    assert np.all(v[end - 3:end + 1] <= track.cap_mps[end - 3:end + 1] + 1e-9)


def test_a_coast_point_moves_the_profile_continuously(beijing):
    """Inside one cell the coast point blends the cell between drive and coast: the energy
    moves in small steps with the coast gene, not in steps of a whole cell."""
    problem = _problem(beijing, 8, 141.3)
    enc = Encoding.for_track(problem.track)
    s = enc.n_pieces
    start, end, _ = enc.pieces[1]
    u = np.ones((11, enc.dim))
    u[:, s:2 * s] = NO_COAST
    cell = start + 60                  # the coast point sweeps across this cell (cruising)
    u[:, s + 1] = (cell + np.linspace(0.0, 1.0, 11) - start) / (end - start)
    u[:, -1] = 0.5
    energy = decode(problem, u).energy_j
    steps = np.diff(energy)
    assert energy[-1] - energy[0] > 1e5   # the cell's traction: 0.2 MJ
    # a later coast point drives longer, by the same energy per tenth of the cell
    assert np.all(steps > 0.0)
    assert np.max(steps) < 0.15 * (energy[-1] - energy[0])


def test_the_decoder_brakes_only_for_the_braking_curve(beijing):
    """A cruise speed below the speed a descent gives is approached by coasting (braking to it
    only dissipates energy): every braking cell is within 1 m/s of the braking curve (limits,
    the stop), and braking keeps to the full-braking envelope."""
    problem = _problem(beijing, 2, 168.5)   # a 20-24 per mille descent after the start
    track = problem.track
    enc = Encoding.for_track(track)
    s = enc.n_pieces
    u = np.zeros(enc.dim)
    u[0] = 1.0
    u[s:2 * s] = NO_COAST              # drive everywhere, cruise speeds 0.3 x the top speed
    u[-1] = 0.5
    batch, modes = decode(problem, u[None], modes=True)
    v, a = batch.v_mps[0], batch.a_mps2[0]
    braking = np.flatnonzero(modes[0] == Mode.BRAKE)
    assert braking.size                 # the stop
    curve_v = np.sqrt(2.0 * track.service_curve_e)
    assert np.all(curve_v[braking] - v[braking] <= 1.0)
    assert np.max(v[1:90]) > 15.0       # the descent speeds the train up past 6.7 m/s
    share = -a[braking] / track.braking_decel(braking, v[braking])
    assert np.max(share) <= 1.0 + 1e-3
