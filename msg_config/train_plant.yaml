# Default parameters of the delayed train plant (metro_ato.nodes.plant_node). It publishes /clock.
/**/train_plant:
  ros__parameters:
    dt_s: 0.01
    delay_s: 0.8             # transport delay T_d (Table 8, experiment 2)
    lag_s: 0.2               # actuator lag tau
    mass_error_pct: 0.0
    resistance_error_pct: 0.0
    speed_noise_std_mps: 0.0
    seed: 1
    rate: 0.0                # 0 = lockstep as fast as possible; r = r x real time
    dwell_s: 2.0
    max_overrun_s: 60.0
    departure_readers: ""    # nodes that must read train/state (and /clock) before the train
                             # moves, e.g. "tracking_controller,recorder" (the launcher sets it)
    match_timeout_s: 10.0
