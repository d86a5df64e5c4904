"""Prints a digest of closed-loop runs (every controller; nominal, mass +10 %, noisy gusty
train) of the pickled profile given as argv[1], of the planners' decoder on random
populations (Qingdao; Yizhuang 8 -> 9, with coasts carried across limit drops), and the
build it ran on. Run as a subprocess by test_compiled.py, once compiled and once with
METRO_ATO_PURE_PYTHON=1."""
import hashlib
import json
import pickle
import sys

import numpy as np

import metro_ato
from metro_ato.control import make_controller, run_closed_loop
from metro_ato.io import load_interval, load_train
from metro_ato.planning import PlanningProblem
from metro_ato.planning.decoding import Encoding, decode
from metro_ato.plant import PlantParams, TrainPlant
from metro_ato.safety import compute_safety_limits

CASES = ({}, {"mass_error_pct": 10.0},
         {"speed_noise_std_mps": 0.02, "position_noise_std_m": 0.01,
          "disturbance_std_mps2": 0.02})


def main() -> None:
    with open(sys.argv[1], "rb") as f:
        profile = pickle.load(f)
    vehicle, line = load_train(), load_interval()
    limits = compute_safety_limits(vehicle, line)
    digest = hashlib.sha256()
    for name in ("atsmc-dob", "atsmc", "stsmc", "pid"):
        for case in CASES:
            plant = TrainPlant(vehicle, line, PlantParams(delay_s=0.8, lag_s=0.2, **case),
                               np.random.default_rng(7), limits=limits)
            ctrl = make_controller(name, 0.8, 0.2, envelope=plant.nominal_tables)
            res = run_closed_loop(profile, ctrl, plant, limit=limits.safety)
            for column in (res.t_s, res.s_m, res.v_mps, res.a_cmd_mps2, res.traction_n,
                           res.braking_n):
                digest.update(np.ascontiguousarray(column, dtype=np.float64).tobytes())
            digest.update(repr(sorted(res.summary().items())).encode())
    decoded = (PlanningProblem(vehicle, line, 147.0),
               PlanningProblem(load_train("ttobench:CN_Beijing_Subway"),
                               load_interval("ttobench:CN_Songjiazhuang_Yizhuang", 8, 9),
                               141.3, speed_limit="line"))
    for problem in decoded:
        enc = Encoding.for_track(problem.track)
        u = np.random.default_rng(3).random((24, enc.dim))
        u[:8, 2 * enc.n_pieces:-1] = 1.0        # x2 at every drop
        batch, modes = decode(problem, u, modes=True)
        for column in (batch.e, batch.a_mps2, modes):
            digest.update(np.ascontiguousarray(column).tobytes())
    print(json.dumps({"build": metro_ato.BUILD, "digest": digest.hexdigest()}))


if __name__ == "__main__":
    main()
